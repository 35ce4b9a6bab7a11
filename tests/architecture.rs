//! The layer rule, read from the sources (ARCHITECTURE.md explains it): every top-level module of the library
//! belongs to one layer; a module imports only from its own layer or the layers below, never above, and the
//! modules of one layer form no cycle. The pure layers (everything up to the session and the view model) name
//! no window, no hardware and no wall clock, and only the window layer names egui. A new top-level module must
//! be given its layer here.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The layers, lowest first, and their top-level modules.
const LAYERS: &[(&str, &[&str])] = &[
    ("base", &["bounds", "files", "rng", "stop", "svg"]),
    (
        "core",
        &[
            "learner",
            "config",
            "game",
            "stats",
            "montecarlo",
            "planning",
            "questionnaire",
        ],
    ),
    ("records", &["timeline"]),
    ("session", &["session"]),
    ("hardware", &["robot", "audio", "buttons", "iristk"]),
    ("view", &["view"]),
    ("run", &["run", "exit"]),
    ("review", &["review"]),
    ("window", &["ui"]),
];

/// The layers that must stay plain Rust: no window, no hardware, no wall clock (time is passed in).
const PURE: &[&str] = &["base", "core", "records", "session", "view"];

/// What a pure layer may not name.
const IMPURE: &[&str] = &[
    "egui",
    "eframe",
    "serialport",
    "rodio",
    "hidapi",
    "Instant::now",
    "SystemTime",
];

/// What only the window layer may name.
const WINDOW_ONLY: &[&str] = &["egui", "eframe"];

/// What no library module names: the library's errors are typed; `anyhow` is the binary's (`main.rs`,
/// `cli/`) alone.
const BINARY_ONLY: &[&str] = &["anyhow"];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|(_, ms)| ms.contains(&module))
}

/// The top-level module a source file belongs to (`src/robot/sim/mod.rs` is `robot`); None for the crate's
/// root and the binary.
fn module_of(path: &str) -> Option<String> {
    let rest = path.strip_prefix("src/")?;
    if rest == "lib.rs" || rest == "main.rs" {
        return None;
    }
    let first = rest.split('/').next()?;
    Some(first.trim_end_matches(".rs").to_string())
}

/// The code of a line without its comment and without the text of its strings (a `//` outside a string
/// ends the code).
fn code_of(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut in_str = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if in_str => {
                chars.next();
            }
            // the character '"' is not a string
            '\'' if !in_str && chars.peek() == Some(&'"') => {
                chars.next();
            }
            '"' => {
                in_str = !in_str;
                out.push('"');
            }
            '/' if !in_str && chars.peek() == Some(&'/') => break,
            _ if in_str => {}
            c => out.push(c),
        }
    }
    out
}

/// The top-level modules a line of code names through `crate::`, including those of `crate::{a, b::c}`.
fn crate_refs(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(at) = rest.find("crate::") {
        // `kaspar_teach_crate::` or `my_crate::` are not this crate
        let before = rest[..at].chars().next_back();
        rest = &rest[at + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0;
            let mut start = true;
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => start = true,
                    c if start && (c.is_alphanumeric() || c == '_') => {
                        let ident: String = group[i..]
                            .chars()
                            .take_while(|c| c.is_alphanumeric() || *c == '_')
                            .collect();
                        out.push(ident);
                        start = false;
                    }
                    _ => {}
                }
            }
        } else {
            let ident: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !ident.is_empty() {
                out.push(ident);
            }
        }
    }
    out
}

/// Every breach of the rule in these sources, as readable lines.
fn violations(sources: &[(String, String)], modules: &BTreeSet<String>) -> Vec<String> {
    let mut out = Vec::new();
    for m in modules {
        if layer_of(m).is_none() {
            out.push(format!(
                "module `{m}` has no layer: give it one in tests/architecture.rs and ARCHITECTURE.md"
            ));
        }
    }
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (path, text) in sources {
        let Some(module) = module_of(path) else {
            continue;
        };
        let Some(mine) = layer_of(&module) else {
            continue;
        };
        let pure = PURE.contains(&LAYERS[mine].0);
        for (n, line) in text.lines().enumerate() {
            let code = code_of(line);
            for dep in crate_refs(&code) {
                if dep == module || dep == "self" || dep == "super" {
                    continue;
                }
                match layer_of(&dep) {
                    Some(theirs) if theirs > mine => out.push(format!(
                        "{path}:{}: `{module}` ({}) imports `{dep}` ({}), a layer above it",
                        n + 1,
                        LAYERS[mine].0,
                        LAYERS[theirs].0
                    )),
                    _ => {}
                }
                edges.entry(module.clone()).or_default().insert(dep);
            }
            // what the layer may not name, and why
            let (forbidden, why): (&[&str], &str) = if pure {
                (IMPURE, "is in a pure layer")
            } else if LAYERS[mine].0 != "window" {
                (WINDOW_ONLY, "is not the window")
            } else {
                (&[], "")
            };
            for word in forbidden.iter().filter(|w| code.contains(*w)) {
                out.push(format!(
                    "{path}:{}: `{module}` ({}) {why} but names `{word}`",
                    n + 1,
                    LAYERS[mine].0
                ));
            }
            for word in BINARY_ONLY.iter().filter(|w| code.contains(*w)) {
                out.push(format!(
                    "{path}:{}: `{module}` is in the library but names `{word}` (give it a typed error)",
                    n + 1
                ));
            }
        }
    }
    // cycles: a depth-first walk over the modules' imports
    fn walk(
        m: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
        cycles: &mut BTreeSet<String>,
    ) {
        if let Some(i) = path.iter().position(|p| p == m) {
            let mut cycle = path[i..].to_vec();
            cycle.push(m.to_string());
            cycles.insert(cycle.join(" -> "));
            return;
        }
        if done.contains(m) {
            return;
        }
        path.push(m.to_string());
        for d in edges.get(m).into_iter().flatten() {
            walk(d, edges, path, done, cycles);
        }
        path.pop();
        done.insert(m.to_string());
    }
    let mut cycles = BTreeSet::new();
    let mut done = BTreeSet::new();
    for m in edges.keys() {
        walk(m, &edges, &mut Vec::new(), &mut done, &mut cycles);
    }
    out.extend(
        cycles
            .into_iter()
            .map(|c| format!("a cycle of imports: {c}")),
    );
    out
}

/// The library's sources as (path from the crate root, text), and its top-level modules from lib.rs.
fn the_sources() -> (Vec<(String, String)>, BTreeSet<String>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    let mut stack = vec![root.join("src")];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                files.push((rel, std::fs::read_to_string(&p).unwrap()));
            }
        }
    }
    files.sort();
    let lib = std::fs::read_to_string(root.join("src/lib.rs")).unwrap();
    let modules = lib
        .lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod "))
        .map(|m| m.trim_end_matches(';').to_string())
        .collect();
    (files, modules)
}

#[test]
fn no_module_imports_a_layer_above_it_and_the_pure_layers_stay_pure() {
    let (sources, modules) = the_sources();
    assert!(sources.len() > 40, "read the sources: {}", sources.len());
    assert!(modules.len() >= 15, "read lib.rs: {modules:?}");
    let found = violations(&sources, &modules);
    assert!(found.is_empty(), "{}", found.join("\n"));
}

#[test]
fn every_layer_named_here_exists() {
    let (_, modules) = the_sources();
    for (layer, ms) in LAYERS {
        for m in *ms {
            assert!(
                modules.contains(*m),
                "layer {layer} names `{m}`, which lib.rs does not have"
            );
        }
    }
}

/// The checker itself: it must catch an import from above, a wall clock or a window in a pure layer, a cycle
/// inside a layer, and a module without a layer; and it must not be fooled by comments or strings.
#[test]
fn the_rule_catches_what_it_is_meant_to() {
    let modules: BTreeSet<String> = LAYERS
        .iter()
        .flat_map(|(_, ms)| ms.iter().map(std::string::ToString::to_string))
        .collect();
    let src = |path: &str, text: &str| (path.to_string(), text.to_string());
    let clean = [
        src(
            "src/game/mod.rs",
            "use crate::config::Config;\n// crate::ui is only named in a comment\n",
        ),
        src(
            "src/ui/mod.rs",
            "use crate::{game::Game, live::{Snapshot, NextView}};\n",
        ),
        src(
            "src/timeline/mod.rs",
            "let s = \"see https://example.org // crate::ui\";\n",
        ),
    ];
    assert_eq!(violations(&clean, &modules), Vec::<String>::new());

    let upward = [src(
        "src/learner/mod.rs",
        "use crate::{config::Config, ui::App};\n",
    )];
    let v = violations(&upward, &modules);
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(
        v[0].contains("src/learner/mod.rs:1") && v[0].contains("`ui`"),
        "{v:?}"
    );

    let clock = [
        src("src/game/mod.rs", "let t = std::time::Instant::now();\n"),
        src("src/session/parts.rs", "use egui::Ui;\n"),
        src("src/view.rs", "let _ = std::time::SystemTime::now();\n"),
    ];
    assert_eq!(violations(&clock, &modules).len(), 3);
    // a wall clock in the hardware layer is its business, a window is not
    let hardware = [src(
        "src/robot/bus.rs",
        "let t = std::time::Instant::now();\n",
    )];
    assert!(violations(&hardware, &modules).is_empty());
    let keys = [src(
        "src/buttons/keymap.rs",
        "pub fn key() -> eframe::egui::Key {}\n",
    )];
    assert_eq!(violations(&keys, &modules).len(), 2);

    // anyhow is the binary's: in the library it is a breach, in cli/ it is not
    let errors = [
        src("src/review/mod.rs", "fn open() -> anyhow::Result<()> {}\n"),
        src("src/cli/records.rs", "fn open() -> anyhow::Result<()> {}\n"),
    ];
    let v = violations(&errors, &modules);
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(v[0].contains("src/review/mod.rs:1"), "{v:?}");

    let cycle = [
        src("src/robot/mod.rs", "use crate::buttons::Box;\n"),
        src("src/buttons/mod.rs", "use crate::robot::BodyConfig;\n"),
    ];
    let v = violations(&cycle, &modules);
    assert!(
        v.iter()
            .any(|l| l.contains("cycle") && l.contains("buttons -> robot -> buttons")),
        "{v:?}"
    );

    let mut more = modules.clone();
    more.insert("gadget".into());
    let v = violations(&[], &more);
    assert!(
        v.iter().any(|l| l.contains("`gadget` has no layer")),
        "{v:?}"
    );
}

/// The lines of a source outside its test module (`#[cfg(test)]` followed by `mod`, to its closing brace at
/// the start of a line).
fn lines_outside_tests(text: &str) -> usize {
    code_outside_tests(text).len()
}

/// A room is split by what it owns before it grows past 500 lines of code (its tests do not count).
#[test]
fn no_library_file_has_more_than_500_lines_outside_its_tests() {
    let (sources, _) = the_sources();
    let big: Vec<String> = sources
        .iter()
        .map(|(path, text)| (path, lines_outside_tests(text)))
        .filter(|(_, n)| *n > 500)
        .map(|(path, n)| format!("{path}: {n}"))
        .collect();
    assert!(big.is_empty(), "{big:?}");
    let sample = "fn a() {}\n#[cfg(test)]\nmod tests {\n    fn b() {}\n}\nfn c() {}\n";
    assert_eq!(lines_outside_tests(sample), 2);
}

/// The code of a source outside its test module, line by line (see [`lines_outside_tests`]).
fn code_outside_tests(text: &str) -> Vec<(usize, String)> {
    let lines: Vec<&str> = text.lines().collect();
    let (mut out, mut i) = (Vec::new(), 0);
    while i < lines.len() {
        if lines[i].starts_with("#[cfg(test)]")
            && lines.get(i + 1).is_some_and(|l| l.starts_with("mod "))
        {
            while i < lines.len() && lines[i] != "}" {
                i += 1;
            }
        } else {
            out.push((i + 1, code_of(lines[i])));
        }
        i += 1;
    }
    out
}

/// The ways a source can write a file, create a folder or move one.
const WRITERS: [&str; 9] = [
    "File::create(",
    "OpenOptions::new(",
    "fs::write(",
    "fs::copy(",
    "fs::rename(",
    "create_dir_all(",
    "create_dir(",
    "DirBuilder::new(",
    "wav_to_file(",
];

/// The few places that may write without the output guard, and why.
const UNGUARDED: [(&str, &str); 5] = [
    ("src/files.rs", "the output guard itself"),
    (
        "src/timeline/writer.rs",
        "the recording: created new (never over a file), 0600, in a folder made 0700",
    ),
    (
        "src/timeline/side.rs",
        "a recording's side files (notes, answers): appended, 0600",
    ),
    (
        "src/robot/bus.rs",
        "the USB adapter's latency knob in /sys, no file of the program's",
    ),
    (
        "src/ui/questionnaire.rs",
        "moves the answers given before a start onto its recording's side-file name, never over one",
    ),
];

/// Where a source writes outside the guard: (path:line, the code).
fn unguarded_writes(sources: &[(String, String)]) -> Vec<String> {
    let mut out = Vec::new();
    for (path, text) in sources {
        if UNGUARDED.iter().any(|(p, _)| p == path) {
            continue;
        }
        for (n, code) in code_outside_tests(text) {
            // `files::create_dir(` is the guard's own folder maker
            let code = code.replace("files::create_dir(", "files::guarded_dir(");
            if WRITERS.iter().any(|w| code.contains(w)) {
                out.push(format!("{path}:{n}: {}", code.trim()));
            }
        }
    }
    out
}

/// Every file the program writes goes through the output guard (`kaspar_teach::files`: never an input, an
/// existing file only with --force, never a side file's name or a link, complete or not at all, 0600): a new
/// writer that bypasses it fails here.
#[test]
fn every_file_the_program_writes_goes_through_the_output_guard() {
    let (sources, _) = the_sources();
    let found = unguarded_writes(&sources);
    assert!(
        found.is_empty(),
        "writes outside the output guard: {found:#?}"
    );
    // the check catches each way of writing, and not the guard's own calls, comments, strings or tests
    let sample = |code: &str| vec![("src/review/x.rs".to_string(), code.to_string())];
    for w in WRITERS {
        let line = format!("    let f = std::{w}path);\n");
        assert_eq!(unguarded_writes(&sample(&line)).len(), 1, "{w}");
    }
    for fine in [
        "    crate::files::create_dir(dir)?;\n",
        "    // std::fs::write(path, bytes)\n",
        "    let s = \"fs::write(\";\n",
        "#[cfg(test)]\nmod tests {\n    fn t() { std::fs::write(p, b).unwrap(); }\n}\n",
    ] {
        assert!(unguarded_writes(&sample(fine)).is_empty(), "{fine}");
    }
}
