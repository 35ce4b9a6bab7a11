//! The README's set-up is complete: every program the tests start and every library the window opens at run
//! time (with dlopen, which no build step sees) is installed by tools/setup-debian.sh, since a minimal Debian 12
//! has none of them. A test that starts a program not listed here fails until it is listed with its package
//! and the package is in the script. The whole proof, on a fresh debootstrap chroot, is
//! tools/minimal-debian-check.sh.

use std::collections::BTreeSet;
use std::path::Path;

/// Programs every Debian system has (its essential packages: bash, dash).
const ESSENTIAL: &[&str] = &["bash", "sh"];

/// The programs the tests start, directly or through a script of tools/, and the Debian package of each.
const PROGRAMS: &[(&str, &str)] = &[
    ("Xvfb", "xvfb"),
    ("xdotool", "xdotool"),
    ("import", "imagemagick"),
    ("convert", "imagemagick"),
    // tools/paper-comparison.sh (tests/questionnaires.rs), and the interpreter of .venv-sdk
    ("python3", "python3"),
    // the build script stamps the commit (--version), and tests/cli.rs compares it with git's
    ("git", "git"),
];

/// The libraries the window opens with dlopen under Xvfb, by the package that has each, and who opens it.
const LIBRARIES: &[(&str, &str, &str)] = &[
    ("libX11.so.6", "libx11-6", "winit"),
    ("libX11-xcb.so.1", "libx11-xcb1", "winit"),
    ("libXcursor.so.1", "libxcursor1", "winit"),
    ("libXi.so.6", "libxi6", "winit"),
    ("libxkbcommon-x11.so.0", "libxkbcommon-x11-0", "winit"),
    ("libXrandr.so.2", "libxrandr2", "winit"),
    ("libvulkan.so.1", "libvulkan1", "wgpu"),
    (
        "libvulkan_lvp.so",
        "mesa-vulkan-drivers",
        "the Vulkan loader",
    ),
    ("libEGL.so.1", "libegl1", "wgpu (its GL backend)"),
    ("libEGL_mesa.so.0", "libegl-mesa0", "libEGL"),
    ("swrast_dri.so", "libgl1-mesa-dri", "libEGL_mesa"),
];

/// Other packages the build and the tests need: the Dynamixel SDK's virtual environment, TLS for crates.io
/// and PyPI, and GStreamer's headers (the build links it) and the plugins the media tests decode and encode
/// with (base: uridecodebin, Vorbis, conversion, resampling, the app sink; good: Matroska, VP8, WAV).
const OTHERS: &[&str] = &[
    "build-essential",
    "pkg-config",
    "libasound2-dev",
    "libgstreamer1.0-dev",
    "libgstreamer-plugins-base1.0-dev",
    "gstreamer1.0-plugins-base",
    "gstreamer1.0-plugins-good",
    "python3-venv",
    "python3-numpy",
    "ca-certificates",
];

/// The names in the script's `packages=( ... )`.
fn installed_by_setup() -> BTreeSet<String> {
    let script = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/setup-debian.sh"),
    )
    .unwrap();
    let start = script.find("packages=(").expect("a packages=( list") + "packages=(".len();
    let end = start + script[start..].find(')').unwrap();
    script[start..end]
        .split_whitespace()
        .map(str::to_string)
        .collect()
}

/// Every literal program name in `Command::new("...")` and the real-window test's `tool("...")`.
fn programs_started_by_tests() -> BTreeSet<(String, String)> {
    let mut found = BTreeSet::new();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for folder in ["tests", "tests/common", "benches"] {
        let Ok(entries) = std::fs::read_dir(root.join(folder)) else {
            continue;
        };
        for entry in entries {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "rs") || path.ends_with("tests/setup.rs") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            for call in ["Command::new(\"", "tool(\""] {
                for (at, _) in text.match_indices(call) {
                    let rest = &text[at + call.len()..];
                    let name = &rest[..rest.find('"').unwrap()];
                    found.insert((
                        name.to_string(),
                        path.file_name().unwrap().to_string_lossy().into_owned(),
                    ));
                }
            }
        }
    }
    found
}

#[test]
fn setup_debian_installs_every_program_the_tests_start() {
    let setup = installed_by_setup();
    let started = programs_started_by_tests();
    assert!(
        started.iter().any(|(p, _)| p == "Xvfb"),
        "the scan finds the real-window test's programs: {started:?}"
    );
    for (program, file) in &started {
        assert_ne!(
            program, "kill",
            "{file} runs kill, which a minimal Debian lacks (procps): send the signal with nix::sys::signal::kill"
        );
        if ESSENTIAL.contains(&program.as_str()) {
            continue;
        }
        let package = PROGRAMS
            .iter()
            .find(|(p, _)| p == program).map_or_else(|| {
                panic!(
                    "{file} starts {program}: name its Debian package in PROGRAMS here and in tools/setup-debian.sh"
                )
            }, |(_, pkg)| *pkg);
        assert!(
            setup.contains(package),
            "{file} starts {program}, from {package}, which tools/setup-debian.sh does not install"
        );
    }
    for (program, package) in PROGRAMS {
        assert!(
            setup.contains(*package),
            "{program} comes from {package}, which tools/setup-debian.sh does not install"
        );
    }
}

#[test]
fn setup_debian_installs_the_libraries_the_window_opens_at_run_time() {
    let setup = installed_by_setup();
    for (library, package, by) in LIBRARIES {
        assert!(
            setup.contains(*package),
            "{by} opens {library} at run time, from {package}, which tools/setup-debian.sh does not install"
        );
    }
    for package in OTHERS {
        assert!(
            setup.contains(*package),
            "tools/setup-debian.sh does not install {package}"
        );
    }
}

/// The package's `depends` in Cargo.toml (cargo-deb's metadata): what it names besides `$auto`.
fn package_depends() -> BTreeSet<String> {
    let manifest =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml")).unwrap();
    let meta = &manifest[manifest
        .find("[package.metadata.deb]")
        .expect("cargo-deb's metadata")..];
    let line = meta
        .lines()
        .find_map(|l| l.strip_prefix("depends = \""))
        .expect("a depends line");
    line.trim_end_matches('"')
        .split(',')
        .flat_map(|d| d.split('|'))
        .map(|d| d.trim().to_string())
        .collect()
}

/// The package pulls in, on a bare Debian 12, what the window and the media open at run time and no linker
/// sees (cargo-deb's `$auto` finds only what the program links).
#[test]
fn the_package_depends_on_what_the_window_and_the_media_open_at_run_time() {
    let depends = package_depends();
    assert!(depends.contains("$auto"), "{depends:?}");
    for (library, package, by) in LIBRARIES {
        assert!(
            depends.contains(*package),
            "{by} opens {library} at run time, from {package}, which the package does not depend on"
        );
    }
    for plugins in ["gstreamer1.0-plugins-base", "gstreamer1.0-plugins-good"] {
        assert!(depends.contains(plugins), "the media need {plugins}");
    }
}
