//! Stamps the binary with the git commit it was built from (`kaspar-teach --version`), or "unknown commit"
//! when built outside a git checkout (a source package).

use std::process::Command;

fn main() {
    let git = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let commit = git(&["rev-parse", "--short=12", "HEAD"])
        .map_or_else(|| "unknown commit".into(), |c| format!("commit {c}"));
    println!("cargo:rustc-env=KASPAR_TEACH_COMMIT={commit}");
    // a new commit or a checkout changes HEAD or the branch it names
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        println!("cargo:rerun-if-changed={dir}/HEAD");
        if let Some(head) = git(&["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo:rerun-if-changed={dir}/{head}");
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
}
