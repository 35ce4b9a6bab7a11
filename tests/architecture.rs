//! The layer rule, read from the sources parsed as Rust (`syn`; ARCHITECTURE.md explains it): every top-level
//! module of the library belongs to one layer; a module names only its own layer or the layers below, never
//! above, and the modules of one layer form no cycle. Every path counts: `use` trees over many lines,
//! `super::` paths that leave their module, aliases, re-exports, paths inside macros. The pure layers
//! (everything up to the session and the view model) name no window, no hardware, no wall clock and no
//! ambient randomness, and only the window layer names egui. A new top-level module (public or private) must
//! be given its layer here.

// the checker's self-test is one table of cases after another: its length is the cases'
#![allow(clippy::too_many_lines)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The layers, lowest first, and their top-level modules.
const LAYERS: &[(&str, &[&str])] = &[
    ("base", &["bounds", "files", "rng", "stop", "svg"]),
    (
        "core",
        &[
            "learner",
            "align",
            "body",
            "config",
            "game",
            "stats",
            "montecarlo",
            "planning",
            "questionnaire",
        ],
    ),
    ("records", &["timeline", "study"]),
    ("session", &["session"]),
    (
        "hardware",
        &["robot", "audio", "buttons", "iristk", "media"],
    ),
    ("view", &["view"]),
    ("run", &["run", "exit", "places"]),
    ("review", &["review"]),
    ("window", &["ui"]),
];

/// The layers that must stay plain Rust: no window, no hardware, no wall clock (time is passed in).
const PURE: &[&str] = &["base", "core", "records", "session", "view"];

/// What a pure layer may not name (a path naming these segments in a row): a window, hardware and its
/// drivers, the wall clock, sleeping, and randomness that is not passed in.
const IMPURE: &[&[&str]] = &[
    &["egui"],
    &["eframe"],
    &["serialport"],
    &["rodio"],
    &["hidapi"],
    &["rustypot"],
    &["nix"],
    &["Instant", "now"],
    // the wall clock's type under any name (`use std::time::Instant as Clock`)
    &["time", "Instant"],
    &["SystemTime"],
    &["thread", "sleep"],
    &["rand", "rng"],
    &["rand", "random"],
    &["thread_rng"],
    // the network and other processes are hardware of their own
    &["std", "net"],
    &["std", "process"],
    &["tokio"],
];

/// What a pure layer may name although it matches [`IMPURE`]: the process's own id, which names a temporary
/// file uniquely and reads neither clock nor hardware.
const PURE_EXCEPTIONS: &[&[&str]] = &[&["std", "process", "id"]];

/// What only the window layer may name.
const WINDOW_ONLY: &[&[&str]] = &[&["egui"], &["eframe"]];

/// What no library module names: the library's errors are typed; `anyhow` is the binary's (`main.rs`,
/// `cli/`) alone.
const BINARY_ONLY: &[&[&str]] = &[&["anyhow"]];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|(_, ms)| ms.contains(&module))
}

/// The module path of a library source (`src/robot/sim/mod.rs` is `robot::sim`, `src/lib.rs` the crate's
/// root); None for the binary (`main.rs`, `cli/`).
fn module_path_of(path: &str) -> Option<Vec<String>> {
    let rest = path.strip_prefix("src/")?.strip_suffix(".rs")?;
    if rest == "main" || rest.starts_with("cli/") || rest == "cli" {
        return None;
    }
    if rest == "lib" {
        return Some(Vec::new());
    }
    let mut parts: Vec<String> = rest.split('/').map(str::to_string).collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    Some(parts)
}

/// A path a source names, with its line and whether it is in test code.
struct Named {
    segments: Vec<String>,
    line: usize,
    test: bool,
}

/// Collects every path of a parsed source: the leaves of `use` trees, the paths of expressions, types,
/// patterns and attributes, a macro's own path and the paths in its tokens, each with the module it is
/// named in (inline modules included).
struct Collector {
    module: Vec<String>,
    named: Vec<(Vec<String>, Named)>,
    tests: usize,
}

/// Whether an item is compiled for tests only (`#[cfg(test)]`, and `#[cfg(all(test, ...))]`).
fn is_cfg_test(attrs: &[syn::Attribute]) -> bool {
    attrs.iter().any(|a| match &a.meta {
        syn::Meta::List(l) => l.path.is_ident("cfg") && l.tokens.to_string().contains("test"),
        _ => false,
    })
}

impl Collector {
    fn push(&mut self, segments: Vec<String>, span: proc_macro2::Span) {
        let named = Named {
            segments,
            line: span.start().line,
            test: self.tests > 0,
        };
        self.named.push((self.module.clone(), named));
    }

    /// The leaves of a `use` tree, each as its whole path (`crate::{a, b::{c as d}}` is `crate::a` and
    /// `crate::b::c`).
    fn use_tree(&mut self, prefix: &mut Vec<String>, tree: &syn::UseTree) {
        match tree {
            syn::UseTree::Path(p) => {
                prefix.push(p.ident.to_string());
                self.use_tree(prefix, &p.tree);
                prefix.pop();
            }
            syn::UseTree::Name(n) => {
                let mut all = prefix.clone();
                all.push(n.ident.to_string());
                self.push(all, n.ident.span());
            }
            syn::UseTree::Rename(r) => {
                let mut all = prefix.clone();
                all.push(r.ident.to_string());
                self.push(all, r.ident.span());
            }
            syn::UseTree::Glob(g) => self.push(prefix.clone(), g.star_token.span),
            syn::UseTree::Group(g) => {
                for t in &g.items {
                    self.use_tree(prefix, t);
                }
            }
        }
    }

    /// The paths in a macro's tokens: runs of identifiers joined by `::`.
    fn tokens(&mut self, tokens: proc_macro2::TokenStream) {
        let mut run: Vec<String> = Vec::new();
        let mut span = proc_macro2::Span::call_site();
        let mut colons = 0;
        for t in tokens {
            match t {
                proc_macro2::TokenTree::Ident(i) => {
                    if run.is_empty() || colons == 2 {
                        if run.is_empty() {
                            span = i.span();
                        }
                        run.push(i.to_string());
                    } else {
                        self.push(std::mem::take(&mut run), span);
                        span = i.span();
                        run.push(i.to_string());
                    }
                    colons = 0;
                }
                proc_macro2::TokenTree::Punct(p) if p.as_char() == ':' && !run.is_empty() => {
                    colons += 1;
                }
                proc_macro2::TokenTree::Group(g) => {
                    if !run.is_empty() {
                        self.push(std::mem::take(&mut run), span);
                    }
                    colons = 0;
                    self.tokens(g.stream());
                }
                _ => {
                    if !run.is_empty() {
                        self.push(std::mem::take(&mut run), span);
                    }
                    colons = 0;
                }
            }
        }
        if !run.is_empty() {
            self.push(run, span);
        }
    }
}

impl<'ast> syn::visit::Visit<'ast> for Collector {
    fn visit_item_mod(&mut self, m: &'ast syn::ItemMod) {
        let test = is_cfg_test(&m.attrs);
        self.tests += usize::from(test);
        if m.content.is_some() {
            self.module.push(m.ident.to_string());
            syn::visit::visit_item_mod(self, m);
            self.module.pop();
        }
        self.tests -= usize::from(test);
    }

    fn visit_item_fn(&mut self, f: &'ast syn::ItemFn) {
        let test = is_cfg_test(&f.attrs) || f.attrs.iter().any(|a| a.path().is_ident("test"));
        self.tests += usize::from(test);
        syn::visit::visit_item_fn(self, f);
        self.tests -= usize::from(test);
    }

    fn visit_item_use(&mut self, u: &'ast syn::ItemUse) {
        let test = is_cfg_test(&u.attrs);
        self.tests += usize::from(test);
        self.use_tree(&mut Vec::new(), &u.tree);
        self.tests -= usize::from(test);
    }

    fn visit_path(&mut self, p: &'ast syn::Path) {
        let segments = p.segments.iter().map(|s| s.ident.to_string()).collect();
        let span = p
            .segments
            .first()
            .map_or_else(proc_macro2::Span::call_site, |s| s.ident.span());
        self.push(segments, span);
        syn::visit::visit_path(self, p);
    }

    fn visit_macro(&mut self, m: &'ast syn::Macro) {
        self.visit_path(&m.path);
        self.tokens(m.tokens.clone());
    }
}

/// A path as the crate's own absolute path (`crate::`, `self::` and `super::` resolved from `module`);
/// None for a path that starts elsewhere (std, another crate, a local name).
fn resolve(module: &[String], segments: &[String]) -> Option<Vec<String>> {
    let first = segments.first()?;
    match first.as_str() {
        "crate" => Some(segments[1..].to_vec()),
        "self" => Some(module.iter().chain(&segments[1..]).cloned().collect()),
        "super" => {
            let ups = segments.iter().take_while(|s| *s == "super").count();
            let base = module.len().checked_sub(ups)?;
            Some(
                module[..base]
                    .iter()
                    .chain(&segments[ups..])
                    .cloned()
                    .collect(),
            )
        }
        _ => None,
    }
}

/// Whether `segments` hold `word` in a row.
fn names(segments: &[String], word: &[&str]) -> bool {
    segments
        .windows(word.len())
        .any(|w| w.iter().zip(word).all(|(a, b)| a == b))
}

/// Every path a source names, parsed; a source that does not parse is a breach of its own.
fn paths_of(path: &str, text: &str) -> Result<Vec<(Vec<String>, Named)>, String> {
    let Some(module) = module_path_of(path) else {
        return Ok(Vec::new());
    };
    let file = syn::parse_file(text).map_err(|e| format!("{path}: does not parse: {e}"))?;
    let mut c = Collector {
        module,
        named: Vec::new(),
        tests: 0,
    };
    syn::visit::Visit::visit_file(&mut c, &file);
    Ok(c.named)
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
        let named = match paths_of(path, text) {
            Ok(n) => n,
            Err(e) => {
                out.push(e);
                continue;
            }
        };
        for (module, n) in named {
            let Some(top) = module.first() else {
                continue;
            };
            let Some(mine) = layer_of(top) else {
                continue;
            };
            check_path(path, top, mine, &module, &n, &mut out, &mut edges);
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
    // a path named twice on a line (two leaves of one `use` group) is one breach
    let mut seen = BTreeSet::new();
    out.retain(|l| seen.insert(l.clone()));
    out
}

/// One named path of module `module` (top-level `top`, of layer `mine`) against the rule: what it imports
/// from the crate (no layer above, no name without a layer) and what its layer may not name.
fn check_path(
    path: &str,
    top: &str,
    mine: usize,
    module: &[String],
    n: &Named,
    out: &mut Vec<String>,
    edges: &mut BTreeMap<String, BTreeSet<String>>,
) {
    let at = format!("{path}:{}", n.line);
    if let Some(dep) = resolve(module, &n.segments).and_then(|r| r.first().cloned())
        && dep != top
    {
        match layer_of(&dep) {
            Some(theirs) if theirs > mine => out.push(format!(
                "{at}: `{top}` ({}) imports `{dep}` ({}), a layer above it",
                LAYERS[mine].0, LAYERS[theirs].0
            )),
            Some(_) => {}
            None => out.push(format!(
                "{at}: `{top}` names `crate::{dep}`, which has no layer"
            )),
        }
        edges.entry(top.to_string()).or_default().insert(dep);
    }
    if n.test {
        return;
    }
    let pure = PURE.contains(&LAYERS[mine].0);
    let (forbidden, why): (&[&[&str]], &str) = if pure {
        (IMPURE, "is in a pure layer")
    } else if LAYERS[mine].0 != "window" {
        (WINDOW_ONLY, "is not the window")
    } else {
        (&[], "")
    };
    let excepted = pure && PURE_EXCEPTIONS.iter().any(|w| n.segments == *w);
    for word in forbidden
        .iter()
        .filter(|w| !excepted && names(&n.segments, w))
    {
        out.push(format!(
            "{at}: `{top}` ({}) {why} but names `{}`",
            LAYERS[mine].0,
            word.join("::")
        ));
    }
    for word in BINARY_ONLY.iter().filter(|w| names(&n.segments, w)) {
        out.push(format!(
            "{at}: `{top}` is in the library but names `{}` (give it a typed error)",
            word.join("::")
        ));
    }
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
    (files, modules_of_lib(&lib))
}

/// The crate's top-level modules, public or private, but the binary's (`cli`).
fn modules_of_lib(lib: &str) -> BTreeSet<String> {
    let file = syn::parse_file(lib).unwrap();
    file.items
        .iter()
        .filter_map(|i| match i {
            syn::Item::Mod(m) if m.ident != "cli" => Some(m.ident.to_string()),
            _ => None,
        })
        .collect()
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

/// The checker itself: it must catch an import from above in every form a path takes (a `use` group over
/// many lines, `super::` out of its module, an alias, a re-export, a path in a macro), a wall clock, sleep,
/// ambient randomness, a driver or a window in a pure layer, a cycle, a module without a layer (public or
/// private) and a name under `crate::` without one; and it must not be fooled by comments, strings or tests.
#[test]
fn the_rule_catches_what_it_is_meant_to() {
    let modules: BTreeSet<String> = LAYERS
        .iter()
        .flat_map(|(_, ms)| ms.iter().map(std::string::ToString::to_string))
        .collect();
    let src = |path: &str, text: &str| vec![(path.to_string(), text.to_string())];
    let found = |path: &str, text: &str| violations(&src(path, text), &modules);
    let clean = [
        (
            "src/game/mod.rs",
            "use crate::config::Config;\n// crate::ui is only named in a comment\n",
        ),
        (
            "src/ui/mod.rs",
            "use crate::{game::Game, view::{Snapshot, NextView}};\n",
        ),
        (
            "src/timeline/mod.rs",
            "fn f() { let s = \"see https://example.org // crate::ui\"; }\n",
        ),
        (
            "src/session/mod.rs",
            "#[cfg(test)]\nmod tests { fn t() { std::thread::sleep(d); } }\n",
        ),
        (
            "src/robot/sim/mod.rs",
            "use super::body::BodyConfig;\nuse super::super::stop::StopLatch;\n",
        ),
        (
            "src/cli/mod.rs",
            "fn f() -> anyhow::Result<()> { kaspar_teach::ui::run() }\n",
        ),
    ];
    for (path, text) in clean {
        assert_eq!(found(path, text), Vec::<String>::new(), "{path}: {text}");
    }
    // each of these is one import of a layer above, at the line named
    let upward = [
        (
            "src/learner/mod.rs",
            "use crate::{config::Config, ui::App};\n",
            1,
        ),
        (
            "src/learner/mod.rs",
            "use crate::{\n    config::Config,\n    game::{\n        Game,\n    },\n    run::live::LiveHandle,\n};\n",
            6,
        ),
        (
            "src/session/parts.rs",
            "fn f() -> super::super::ui::Console { todo!() }\n",
            1,
        ),
        (
            "src/robot/sim/kaspar.rs",
            "use super::super::super::ui::ConsoleApp;\n",
            1,
        ),
        (
            "src/game/mod.rs",
            "use crate::review as notes;\nfn f() { notes::open(); }\n",
            1,
        ),
        (
            "src/stats/mod.rs",
            "pub use crate::run::runner::Runner;\n",
            1,
        ),
        (
            "src/config.rs",
            "fn f(x: u8) -> bool { matches!(x, crate::ui::KEY) }\n",
            1,
        ),
        (
            "src/timeline/mod.rs",
            "fn f() {\n    tracing::warn!(\"{}\", crate::robot::describe());\n}\n",
            2,
        ),
    ];
    for (path, text, line) in upward {
        let v = found(path, text);
        assert_eq!(v.len(), 1, "{path}: {text}: {v:?}");
        assert!(
            v[0].starts_with(&format!("{path}:{line}:")) && v[0].contains("a layer above"),
            "{v:?}"
        );
    }
    // what a pure layer may not name, each once
    for text in [
        "fn f() { let t = std::time::Instant::now(); }\n",
        "use std::time::Instant;\nfn f() { let _ = Instant::now(); }\n",
        "fn f() { std::thread::sleep(d); }\n",
        "use std::thread;\nfn f() { thread::sleep(d); }\n",
        "fn f() { let r = rand::rng(); }\n",
        "fn f() { let r = rand::thread_rng(); }\n",
        "use rustypot::servo::Servo;\n",
        "fn f() { serialport::new(p, 1).open(); }\n",
        "use nix::sys::signal;\n",
        "use egui::Ui;\n",
        "fn f() { let _ = std::time::SystemTime::now(); }\n",
        "use std::time::Instant as Clock;\nfn f() { let _ = Clock::now(); }\n",
        "use std::time::{Duration, Instant as Clock};\n",
        "fn f() -> u8 { rand::random() }\n",
        "use rand::random;\n",
        "use std::net::TcpStream;\n",
        "fn f() { let _ = std::net::UdpSocket::bind(a); }\n",
        "fn f() { std::process::exit(1); }\n",
        "use std::process::Command;\n",
    ] {
        let v = found("src/session/parts.rs", text);
        let lines: BTreeSet<&str> = v
            .iter()
            .map(|l| l.split(": ").next().unwrap_or(""))
            .collect();
        assert!(
            !v.is_empty() && v.iter().all(|l| l.contains("pure layer")),
            "{text}: {v:?}"
        );
        assert!(lines.len() <= text.lines().count(), "{text}: {v:?}");
    }
    // and what it may: a span of time, the process's own id for a temporary file's name
    for text in [
        "use std::time::Duration;\nfn f() -> Duration { Duration::from_secs(1) }\n",
        "fn f() -> u32 { std::process::id() }\n",
    ] {
        let v = found("src/session/parts.rs", text);
        assert!(v.is_empty(), "{text}: {v:?}");
    }
    // a wall clock in the hardware layer is its business, a window is not (`eframe` and `egui` both)
    assert!(
        found(
            "src/robot/bus.rs",
            "fn f() { let t = std::time::Instant::now(); }\n"
        )
        .is_empty()
    );
    assert_eq!(
        found(
            "src/buttons/keymap.rs",
            "pub fn key() -> eframe::egui::Key { todo!() }\n"
        )
        .len(),
        2
    );
    // anyhow is the binary's: in the library it is a breach
    let v = found(
        "src/review/mod.rs",
        "fn open() -> anyhow::Result<()> { Ok(()) }\n",
    );
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(v[0].contains("src/review/mod.rs:1"), "{v:?}");
    // a name under crate:: that has no layer, and a file that does not parse
    let v = found("src/game/mod.rs", "use crate::gadget::Thing;\n");
    assert!(
        v.iter()
            .any(|l| l.contains("`crate::gadget`, which has no layer")),
        "{v:?}"
    );
    let v = found("src/game/mod.rs", "fn f( {\n");
    assert!(v.iter().any(|l| l.contains("does not parse")), "{v:?}");

    let cycle = [
        (
            "src/robot/mod.rs".to_string(),
            "use crate::buttons::Box;\n".to_string(),
        ),
        (
            "src/buttons/mod.rs".to_string(),
            "use crate::robot::BodyConfig;\n".to_string(),
        ),
    ];
    let v = violations(&cycle, &modules);
    assert!(
        v.iter()
            .any(|l| l.contains("cycle") && l.contains("buttons -> robot -> buttons")),
        "{v:?}"
    );

    // a private module of lib.rs counts like a public one
    let lib = modules_of_lib("pub mod game;\nmod gadget;\n");
    let v = violations(&[], &lib);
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
const WRITERS: [&str; 14] = [
    "File::create(",
    "File::create_new(",
    "File::options(",
    "OpenOptions::new(",
    "hard_link(",
    "fs::symlink(",
    "set_permissions(",
    "fs::write(",
    "fs::copy(",
    "fs::rename(",
    "create_dir_all(",
    "create_dir(",
    "DirBuilder::new(",
    "wav_to_file(",
];

/// The few writes that may bypass the output guard, each by its file and a piece of its code, and why. Every
/// other write in those files goes through the guard as everywhere else, and an entry that matches no write
/// (the code moved or gone) fails too, so that no exemption outlives its reason.
const UNGUARDED: [(&str, &str, &str); 14] = [
    (
        "src/files.rs",
        "OpenOptions::new(",
        "the output guard itself",
    ),
    (
        "src/files.rs",
        "fs::rename(",
        "the output guard itself: complete or not at all",
    ),
    (
        "src/files.rs",
        "DirBuilder::new(",
        "the output guard itself: its folders, 0700",
    ),
    (
        "src/files.rs",
        "create_dir(",
        "the output guard itself: its folder maker",
    ),
    (
        "src/timeline/writer.rs",
        "OpenOptions::new(",
        "the recording: created new (never over a file), 0600, in a folder made 0700",
    ),
    (
        "src/timeline/writer.rs",
        "DirBuilder::new(",
        "the recording's folder, made 0700",
    ),
    (
        "src/timeline/side.rs",
        "OpenOptions::new(",
        "a recording's side files (notes, answers): appended, 0600",
    ),
    (
        "src/robot/bus.rs",
        "fs::write(",
        "the USB adapter's latency knob in /sys, no file of the program's",
    ),
    (
        "src/robot/sim/kaspar.rs",
        "fs::symlink(",
        "the simulated Kaspar's stable port name, a link to its pseudo-terminal",
    ),
    (
        "src/media/record.rs",
        "OpenOptions::new(",
        "the session's video: created new (never over a file) and 0600 beside its recording, then written by GStreamer",
    ),
    (
        "src/study/exclude.rs",
        "OpenOptions::new(",
        "a study's lock file: created empty and 0600 if missing, never written to",
    ),
    (
        "src/study/exclude.rs",
        "set_permissions(",
        "study.ron written anew through the guard keeps the permissions it had (the researcher's)",
    ),
    (
        "src/body/save.rs",
        "set_permissions(",
        "a body file saved through the guard keeps its own permissions, and its backup the same",
    ),
    (
        "src/ui/questionnaire.rs",
        "fs::rename(",
        "moves the answers given before a start onto its recording's side-file name, never over one",
    ),
];

/// Where a source writes outside the guard: (path:line, the code), and the exemptions that match nothing.
fn unguarded_writes(sources: &[(String, String)]) -> Vec<String> {
    let mut out = Vec::new();
    let mut used = vec![false; UNGUARDED.len()];
    for (path, text) in sources {
        for (n, code) in code_outside_tests(text) {
            // `files::create_dir(` is the guard's own folder maker
            let code = code.replace("files::create_dir(", "files::guarded_dir(");
            for w in WRITERS.iter().filter(|w| code.contains(*w)) {
                let exempt = UNGUARDED
                    .iter()
                    .position(|(p, piece, _)| p == path && w.contains(piece.trim_end_matches('(')));
                match exempt {
                    Some(i) => used[i] = true,
                    None => out.push(format!("{path}:{n}: {}", code.trim())),
                }
            }
        }
    }
    if sources.iter().any(|(p, _)| p == "src/files.rs") {
        for ((path, piece, _), used) in UNGUARDED.iter().zip(used) {
            if !used {
                out.push(format!(
                    "{path}: the exemption for {piece} matches no write"
                ));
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
    // an exempt file is exempt for its one way of writing, not for every other
    let writer = |code: &str| vec![("src/timeline/writer.rs".to_string(), code.to_string())];
    assert!(unguarded_writes(&writer("    let f = std::fs::OpenOptions::new();\n")).is_empty());
    assert_eq!(
        unguarded_writes(&writer("    std::fs::write(p, b)?;\n")).len(),
        1
    );
    assert_eq!(
        unguarded_writes(&writer("    std::fs::set_permissions(p, m)?;\n")).len(),
        1
    );
    // and an exemption whose write is gone is said, once the guard's own file is among the sources
    let stale = unguarded_writes(&[("src/files.rs".to_string(), String::new())]);
    assert!(
        stale.iter().any(|l| l.contains("matches no write")),
        "{stale:?}"
    );
    for fine in [
        "    crate::files::create_dir(dir)?;\n",
        "    // std::fs::write(path, bytes)\n",
        "    let s = \"fs::write(\";\n",
        "#[cfg(test)]\nmod tests {\n    fn t() { std::fs::write(p, b).unwrap(); }\n}\n",
    ] {
        assert!(unguarded_writes(&sample(fine)).is_empty(), "{fine}");
    }
}

/// The structs that hold a session's and the console's state, and the parts they hand it to: each found,
/// each of at most 12 fields, so that state stays owned by the part that uses it.
const OWNERS: [(&str, &str); 20] = [
    ("src/session/mod.rs", "Session"),
    ("src/session/mod.rs", "Ending"),
    ("src/session/parts.rs", "Ports"),
    ("src/session/supervisor.rs", "Supervisor"),
    ("src/session/undo.rs", "UndoHistory"),
    ("src/session/lipsync.rs", "LipSync"),
    ("src/session/guard.rs", "MotionGuard"),
    ("src/session/latency.rs", "Latency"),
    ("src/ui/mod.rs", "ConsoleApp"),
    ("src/ui/mod.rs", "Wizard"),
    ("src/ui/mod.rs", "Starting"),
    ("src/ui/start.rs", "StartForm"),
    ("src/ui/button_box.rs", "BoxPanel"),
    ("src/ui/open_dialog.rs", "OpenDialog"),
    ("src/ui/questionnaire_panel.rs", "QuestionnairePanel"),
    ("src/ui/release.rs", "ReleaseStop"),
    ("src/ui/frames.rs", "FrameStats"),
    ("src/ui/study_panel.rs", "StudyPanel"),
    ("src/run/runner.rs", "Runner"),
    ("src/run/live/thread.rs", "SessionThread"),
];

/// The number of fields of struct `name` in `text`, if it is there.
fn fields_of(text: &str, name: &str) -> Option<usize> {
    let file = syn::parse_file(text).ok()?;
    file.items.iter().find_map(|i| match i {
        syn::Item::Struct(s) if s.ident == name => Some(s.fields.len()),
        _ => None,
    })
}

#[test]
fn the_session_the_console_and_their_parts_hold_at_most_12_fields_each() {
    let (sources, _) = the_sources();
    for (path, name) in OWNERS {
        let text = &sources
            .iter()
            .find(|(p, _)| p == path)
            .unwrap_or_else(|| panic!("{path} is gone: update OWNERS"))
            .1;
        let n = fields_of(text, name).unwrap_or_else(|| panic!("no struct {name} in {path}"));
        assert!(n <= 12, "{path}: {name} holds {n} fields (at most 12)");
    }
    let thirteen = (0..13).fold(String::new(), |mut s, i| {
        s.push_str(&format!("f{i}: u8, "));
        s
    });
    assert_eq!(
        fields_of(&format!("struct Big {{ {thirteen} }}"), "Big"),
        Some(13)
    );
}
