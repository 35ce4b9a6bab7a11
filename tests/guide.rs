//! The guide (`docs/guide/`, mdBook) holds everything the README used to document, and the program's every
//! command and flag; its links and the README's resolve, to a file and to a heading.
//!
//! The README as it was before the guide is kept in `tests/data/readme-before-the-guide.md`: each of its
//! inline code spans (the commands, flags, file names, formats, CSV columns and JSON keys it named), each
//! line of its code blocks (the commands to type, the file formats shown whole) and each row of its tables
//! (the figures) must be found in the guide or the README, with links compared by their text.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn guide_src() -> PathBuf {
    root().join("docs/guide/src")
}

/// The guide's chapters, as SUMMARY.md lists them.
fn chapters() -> Vec<PathBuf> {
    let summary = std::fs::read_to_string(guide_src().join("SUMMARY.md")).unwrap();
    links(&summary)
        .into_iter()
        .map(|l| guide_src().join(l))
        .collect()
}

/// The markdown files the links are checked in: the README and every file of the guide's sources.
fn markdown_files() -> Vec<PathBuf> {
    let mut files = vec![root().join("README.md")];
    let mut dir: Vec<PathBuf> = std::fs::read_dir(guide_src())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    dir.sort();
    files.extend(dir);
    files
}

/// Markdown outside code blocks, line by line; code blocks' lines apart.
struct Parts {
    prose: Vec<String>,
    code: Vec<String>,
}

fn parts(text: &str) -> Parts {
    let (mut prose, mut code, mut fence) = (Vec::new(), Vec::new(), false);
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fence = !fence;
        } else if fence {
            code.push(line.to_string());
        } else {
            prose.push(line.to_string());
        }
    }
    Parts { prose, code }
}

/// The inline code spans of a line of prose.
fn code_spans(line: &str) -> Vec<String> {
    let mut spans = Vec::new();
    let mut rest = line;
    while let Some(start) = rest.find('`') {
        let ticks = rest[start..].chars().take_while(|&c| c == '`').count();
        let fence = "`".repeat(ticks);
        let after = &rest[start + ticks..];
        let Some(end) = after.find(&fence) else { break };
        spans.push(after[..end].trim().to_string());
        rest = &after[end + ticks..];
    }
    spans
}

/// A line with its code spans removed, for finding links in what is not code.
fn without_code(line: &str) -> String {
    let mut out = line.to_string();
    for span in code_spans(line) {
        out = out.replacen(&span, "", 1);
    }
    out
}

/// The targets of the `[text](target)` and `![alt](target)` links of a text's prose.
fn links(text: &str) -> Vec<String> {
    let mut found = Vec::new();
    for line in parts(text).prose {
        let line = without_code(&line);
        let mut rest = line.as_str();
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(end) = after.find(')') else { break };
            found.push(after[..end].to_string());
            rest = &after[end..];
        }
    }
    found
}

/// Markdown links replaced by their text: `[Safety](safety.md#x)` is `Safety`; brackets that are no link
/// (`[--seed S]`) are kept.
fn link_text_only(line: &str) -> String {
    let mut out = String::new();
    let mut rest = line;
    while let Some(open) = rest.find('[') {
        let link = rest[open + 1..].find(']').and_then(|close| {
            let after = &rest[open + 1 + close + 1..];
            let end = after.strip_prefix('(')?.find(')')?;
            Some((close, end))
        });
        let Some((close, end)) = link else {
            out.push_str(&rest[..=open]);
            rest = &rest[open + 1..];
            continue;
        };
        let bang = usize::from(rest[..open].ends_with('!'));
        out.push_str(&rest[..open - bang]);
        out.push_str(&rest[open + 1..open + 1 + close]);
        rest = &rest[open + 1 + close + 1 + 1 + end + 1..];
    }
    out.push_str(rest);
    out
}

/// The id mdBook gives a heading: its text without markup, lower case, spaces as dashes, and only letters,
/// digits, `-` and `_` kept.
fn heading_id(heading: &str) -> String {
    link_text_only(heading)
        .replace('`', "")
        .chars()
        .filter_map(|c| {
            if c.is_alphanumeric() || c == '_' || c == '-' {
                Some(c.to_ascii_lowercase())
            } else if c.is_whitespace() {
                Some('-')
            } else {
                None
            }
        })
        .collect()
}

fn heading_ids(text: &str) -> BTreeSet<String> {
    parts(text)
        .prose
        .iter()
        .filter_map(|l| {
            let hashes = l.chars().take_while(|&c| c == '#').count();
            (1..=6)
                .contains(&hashes)
                .then(|| l[hashes..].strip_prefix(' '))
                .flatten()
                .map(heading_id)
        })
        .collect()
}

/// The guide and the README, all in one text, links replaced by their text.
fn documented() -> String {
    let mut all = String::new();
    for path in markdown_files() {
        let text = std::fs::read_to_string(&path).unwrap();
        for line in text.lines() {
            all.push_str(&link_text_only(line));
            all.push('\n');
        }
    }
    all
}

#[test]
fn every_command_flag_and_file_format_the_readme_documented_is_in_the_guide() {
    let old =
        std::fs::read_to_string(root().join("tests/data/readme-before-the-guide.md")).unwrap();
    let now = documented();
    let old = parts(&old);
    let mut lost = Vec::new();
    let mut checked = 0;
    for line in &old.prose {
        for span in code_spans(line) {
            checked += 1;
            if !now.contains(&span) {
                lost.push(format!("the code span `{span}`"));
            }
        }
        // a table's row, cell by cell (a cell may have grown since)
        if line.starts_with('|') {
            for cell in link_text_only(line).split(" | ") {
                let cell = cell.trim_matches(|c: char| c == '|' || c.is_whitespace());
                checked += 1;
                if !cell.is_empty() && !now.contains(cell) {
                    lost.push(format!("the table cell {cell}"));
                }
            }
        }
    }
    for line in old.code.iter().filter(|l| !l.trim().is_empty()) {
        checked += 1;
        if !now.contains(line.trim_end()) {
            lost.push(format!("the code line {line}"));
        }
    }
    assert!(
        checked > 1200,
        "only {checked} items read: the old README is not what it was"
    );
    assert!(
        lost.is_empty(),
        "lost in the move to the guide:\n{}",
        lost.join("\n")
    );
}

/// The subcommands and long flags the program's `--help` lists, for a command and all of its subcommands.
fn commands_and_flags(path: &mut Vec<String>, found: &mut BTreeSet<String>) {
    let out = Command::new(env!("CARGO_BIN_EXE_kaspar-teach"))
        .args(path.iter())
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success(), "{path:?} --help");
    let help = String::from_utf8(out.stdout).unwrap();
    let mut section = "";
    let mut subs = Vec::new();
    for line in help.lines().filter(|l| !l.trim().is_empty()) {
        if !line.starts_with(' ') {
            section = line.trim_end_matches(':');
            continue;
        }
        let word = line.split_whitespace().next().unwrap_or("");
        match section {
            "Commands" if word != "help" => subs.push(word.to_string()),
            // an option's own line, not its description's
            "Options" if word.starts_with('-') => {
                for token in line.split(|c: char| c.is_whitespace() || c == ',') {
                    if let Some(flag) = token.strip_prefix("--") {
                        let flag = flag
                            .split(|c: char| !c.is_ascii_alphanumeric() && c != '-')
                            .next()
                            .unwrap_or("");
                        if !flag.is_empty() && flag != "help" && flag != "version" {
                            found.insert(format!("--{flag}"));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    for sub in subs {
        found.insert(format!("{} {sub}", path.join(" ")).trim().to_string());
        path.push(sub);
        commands_and_flags(path, found);
        path.pop();
    }
}

#[test]
fn every_command_and_flag_of_the_program_is_in_the_guide() {
    let mut found = BTreeSet::new();
    commands_and_flags(&mut Vec::new(), &mut found);
    assert!(
        found.contains("headless") && found.contains("study init") && found.contains("--sessions"),
        "{found:?}"
    );
    assert!(found.len() > 60, "{found:?}");
    let guide = documented();
    let missing: Vec<&String> = found
        .iter()
        .filter(|item| {
            if item.starts_with("--") {
                !guide.match_indices(item.as_str()).any(|(i, _)| {
                    !guide[i + item.len()..]
                        .starts_with(|c: char| c.is_ascii_alphanumeric() || c == '-')
                })
            } else {
                !guide.contains(&format!("kaspar-teach {item}"))
            }
        })
        .collect();
    assert!(missing.is_empty(), "not in the guide: {missing:?}");
}

#[test]
fn every_link_of_the_guide_and_the_readme_resolves_to_a_file_and_a_heading() {
    let mut broken = Vec::new();
    let mut checked = 0;
    for file in markdown_files() {
        let text = std::fs::read_to_string(&file).unwrap();
        for target in links(&text) {
            if target.starts_with("http://") || target.starts_with("https://") {
                continue;
            }
            checked += 1;
            let (path, anchor) = target.split_once('#').unwrap_or((&target, ""));
            let linked = if path.is_empty() {
                file.clone()
            } else {
                file.parent().unwrap().join(path)
            };
            if !linked.exists() {
                broken.push(format!("{}: {target}: no such file", file.display()));
                continue;
            }
            // the book holds only what is under its src/: a chapter may not lead outside it
            if file.starts_with(guide_src())
                && !linked.canonicalize().unwrap().starts_with(guide_src())
            {
                broken.push(format!("{}: {target}: outside the guide", file.display()));
            }
            if !anchor.is_empty() {
                let ids = heading_ids(&std::fs::read_to_string(&linked).unwrap_or_default());
                if !ids.contains(anchor) {
                    broken.push(format!(
                        "{}: {target}: no heading #{anchor}",
                        file.display()
                    ));
                }
            }
        }
    }
    assert!(checked > 30, "only {checked} links");
    assert!(broken.is_empty(), "{}", broken.join("\n"));
}

#[test]
fn every_chapter_is_in_the_summary_and_every_entry_is_a_chapter() {
    let listed: BTreeSet<PathBuf> = chapters().into_iter().collect();
    let files: BTreeSet<PathBuf> = markdown_files()
        .into_iter()
        .skip(1)
        .filter(|p| !p.ends_with("SUMMARY.md"))
        .collect();
    assert_eq!(listed, files);
    for chapter in &listed {
        let text = std::fs::read_to_string(chapter).unwrap();
        assert!(text.starts_with("# "), "{} has no title", chapter.display());
    }
}

#[test]
fn the_readme_is_the_front_door_installing_first_and_under_200_lines() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    assert!(
        readme.lines().count() < 200,
        "{} lines",
        readme.lines().count()
    );
    let headings: Vec<&str> = readme.lines().filter(|l| l.starts_with("## ")).collect();
    assert_eq!(headings.first(), Some(&"## Installing"), "{headings:?}");
    assert_eq!(
        headings.get(1),
        Some(&"## Building from source"),
        "{headings:?}"
    );
    for command in [
        "cargo run --release",
        "cargo test --all-targets",
        "sudo apt install ./kaspar-teach_",
    ] {
        assert!(readme.contains(command), "{command}");
    }
}

#[test]
fn the_link_checker_finds_a_missing_file_and_a_missing_heading() {
    let text =
        "# A title\n\nSee [x](missing.md) and [y](#a-title) and [z](#nowhere), `[no](link.md)`.\n";
    assert_eq!(links(text), ["missing.md", "#a-title", "#nowhere"]);
    let ids = heading_ids(text);
    assert!(ids.contains("a-title") && !ids.contains("nowhere"));
    assert_eq!(
        heading_id("Planning a study: `sweep` and `power`"),
        "planning-a-study-sweep-and-power"
    );
    assert_eq!(
        heading_id("Questionnaires (section 6.3)"),
        "questionnaires-section-63"
    );
    assert_eq!(
        link_text_only("| see [Safety](safety.md#x) |"),
        "| see Safety |"
    );
    assert_eq!(
        link_text_only("`kaspar-teach [gui] [--seed S]`, see [Safety](safety.md) and ![a](b.png)."),
        "`kaspar-teach [gui] [--seed S]`, see Safety and a."
    );
}
