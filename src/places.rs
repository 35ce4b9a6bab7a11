//! Where the program keeps things: the recordings, the learned button boxes, the shipped files and the guide.
//!
//! Two layouts, told apart by what the program is, never by where cargo put it (a `CARGO_TARGET_DIR` outside
//! the tree is common):
//! - **a source build** (built by cargo from a source tree that is still there, with any target folder):
//!   the recordings go into `sessions/` and the learned boxes into `boxes.ron`, both in the current folder,
//!   as they always have; the shipped files are the tree's `assets/` and the guide its `docs/guide/book/`;
//! - **installed** (the package's program, built with the `packaged` feature by `tools/package-deb.sh`, a
//!   program placed beside its shipped files, `<prefix>/bin/` with `<prefix>/share/kaspar-teach/`, or a
//!   source build whose tree is gone): the recordings go into the
//!   user's data folder, `$XDG_DATA_HOME/kaspar-teach/sessions` (`~/.local/share/kaspar-teach/sessions`),
//!   the learned boxes and the stop switch into the config folder, `$XDG_CONFIG_HOME/kaspar-teach/boxes.ron`;
//!   the shipped files are `<prefix>/share/kaspar-teach/` and the guide `<prefix>/share/doc/kaspar-teach/guide/`.
//!
//! An installed program that finds no config folder's `boxes.ron` but a `boxes.ron` in the current folder
//! (learned by an older version run there) reads that one, so nothing learned is lost.

use std::path::{Path, PathBuf};

/// The program's name, as the folders spell it.
const NAME: &str = "kaspar-teach";

/// Where things go, for one layout.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Places {
    /// Run from a source tree (true) or installed.
    pub source_tree: bool,
    /// The default folder of the recordings.
    pub sessions: PathBuf,
    /// The default file of the learned button boxes and stop switches.
    pub boxes: PathBuf,
    /// The folder of the shipped bodies, configuration and voice (`robots/`, `config.ron`, `sounds/`), when
    /// there is one.
    pub shared: Option<PathBuf>,
    /// The guide's first page (`index.html`), where it would be; it may not be built.
    pub guide: Option<PathBuf>,
}

/// The user's standard folders (the XDG base directories on Linux).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UserFolders {
    /// `$XDG_DATA_HOME/kaspar-teach`.
    pub data: PathBuf,
    /// `$XDG_CONFIG_HOME/kaspar-teach`.
    pub config: PathBuf,
}

impl UserFolders {
    /// This user's, from the environment (None when there is no home to find them from).
    pub fn of_this_user() -> Option<Self> {
        let dirs = directories::ProjectDirs::from("", "", NAME)?;
        // a relative HOME would make them move with the current folder
        let whole = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
        Some(Self {
            data: whole(dirs.data_dir()),
            config: whole(dirs.config_dir()),
        })
    }
}

/// What the program is, for its layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Build<'a> {
    /// Built by cargo from this source tree (which holds a `Cargo.toml`).
    Source(&'a Path),
    /// The package's program (the `packaged` feature), or a build whose source tree is gone.
    Installed,
}

impl Build<'static> {
    /// This program's, run from `exe`: installed when built with the `packaged` feature or placed beside its
    /// shipped files (`<prefix>/bin/kaspar-teach` with `<prefix>/share/kaspar-teach/`, as an install by hand
    /// puts it), else the source tree it was compiled from while that tree is there. A target folder never
    /// holds `../share/kaspar-teach`, wherever it is.
    pub fn of_this_program(exe: Option<&Path>) -> Self {
        let tree = Path::new(env!("CARGO_MANIFEST_DIR"));
        let beside_its_files = exe
            .and_then(Path::parent)
            .and_then(Path::parent)
            .is_some_and(|prefix| prefix.join("share").join(NAME).is_dir());
        if cfg!(feature = "packaged") || beside_its_files || !tree.join("Cargo.toml").is_file() {
            Self::Installed
        } else {
            Self::Source(tree)
        }
    }
}

impl Places {
    /// This program's places: from what it is and this user's folders.
    pub fn of_this_program() -> Self {
        let exe = std::env::current_exe().ok();
        let mut places = Self::resolve(
            exe.as_deref(),
            UserFolders::of_this_user(),
            Build::of_this_program(exe.as_deref()),
            Path::new("boxes.ron").is_file(),
        );
        // an installed program names the current folder's file whole, in its help and its messages
        if !places.source_tree && places.boxes.is_relative() {
            places.boxes = std::path::absolute(&places.boxes).unwrap_or(places.boxes);
        }
        places
    }

    /// The places of a program at `exe` (whose folder gives an installed program's prefix), built as
    /// `build`, for a user with these folders; `local_boxes` is whether the current folder holds a
    /// `boxes.ron`.
    pub fn resolve(
        exe: Option<&Path>,
        user: Option<UserFolders>,
        build: Build<'_>,
        local_boxes: bool,
    ) -> Self {
        if let Build::Source(root) = build {
            return Self {
                source_tree: true,
                sessions: PathBuf::from("sessions"),
                boxes: PathBuf::from("boxes.ron"),
                shared: Some(root.join("assets")),
                guide: Some(root.join("docs/guide/book/index.html")),
            };
        }
        let prefix = exe
            .and_then(Path::parent)
            .filter(|bin| bin.file_name().is_some_and(|n| n == "bin"))
            .and_then(Path::parent);
        let shared = prefix
            .map(|p| p.join("share").join(NAME))
            .filter(|s| s.is_dir());
        let guide = prefix.map(|p| p.join("share/doc").join(NAME).join("guide/index.html"));
        let (sessions, boxes) = match user {
            Some(u) => {
                let boxes = u.config.join("boxes.ron");
                let boxes = if local_boxes && !boxes.exists() {
                    PathBuf::from("boxes.ron")
                } else {
                    boxes
                };
                (u.data.join("sessions"), boxes)
            }
            // no home: the current folder, as from a source tree
            None => (PathBuf::from("sessions"), PathBuf::from("boxes.ron")),
        };
        Self {
            source_tree: false,
            sessions,
            boxes,
            shared,
            guide,
        }
    }

    /// A shipped file by its path under the shared folder (`robots/kaspar-3.ron`), if it is there.
    pub fn shipped(&self, relative: &Path) -> Option<PathBuf> {
        let path = self.shared.as_ref()?.join(relative);
        path.is_file().then_some(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn user(home: &Path) -> UserFolders {
        UserFolders {
            data: home.join(".local/share/kaspar-teach"),
            config: home.join(".config/kaspar-teach"),
        }
    }

    #[test]
    fn a_source_build_keeps_sessions_and_boxes_in_the_current_folder_wherever_its_target_folder_is()
    {
        let tree = tempfile::tempdir().unwrap();
        std::fs::write(tree.path().join("Cargo.toml"), "[package]\n").unwrap();
        // a CARGO_TARGET_DIR outside the tree: the program lies elsewhere, and is still the tree's
        let exe = Path::new("/var/cache/cargo-target/release/kaspar-teach");
        let p = Places::resolve(
            Some(exe),
            Some(user(Path::new("/home/r"))),
            Build::Source(tree.path()),
            false,
        );
        assert!(p.source_tree);
        assert_eq!(p.sessions, Path::new("sessions"));
        assert_eq!(p.boxes, Path::new("boxes.ron"));
        assert_eq!(p.shared, Some(tree.path().join("assets")));
        assert_eq!(
            p.guide,
            Some(tree.path().join("docs/guide/book/index.html"))
        );
    }

    #[test]
    fn an_installed_program_records_into_the_users_data_folder_and_learns_into_its_config_folder() {
        let prefix = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(prefix.path().join("share/kaspar-teach")).unwrap();
        let exe = prefix.path().join("bin/kaspar-teach");
        let p = Places::resolve(
            Some(&exe),
            Some(user(Path::new("/home/r"))),
            Build::Installed,
            false,
        );
        assert!(!p.source_tree);
        assert_eq!(
            p.sessions,
            Path::new("/home/r/.local/share/kaspar-teach/sessions")
        );
        assert_eq!(p.boxes, Path::new("/home/r/.config/kaspar-teach/boxes.ron"));
        assert_eq!(p.shared, Some(prefix.path().join("share/kaspar-teach")));
        assert_eq!(
            p.guide,
            Some(
                prefix
                    .path()
                    .join("share/doc/kaspar-teach/guide/index.html")
            )
        );
    }

    #[test]
    fn an_older_boxes_file_in_the_current_folder_is_read_until_the_config_folder_has_one() {
        let home = tempfile::tempdir().unwrap();
        let exe = Path::new("/usr/bin/kaspar-teach");
        let old = Places::resolve(Some(exe), Some(user(home.path())), Build::Installed, true);
        assert_eq!(old.boxes, Path::new("boxes.ron"));
        let config = home.path().join(".config/kaspar-teach");
        std::fs::create_dir_all(&config).unwrap();
        std::fs::write(config.join("boxes.ron"), "[]").unwrap();
        let new = Places::resolve(Some(exe), Some(user(home.path())), Build::Installed, true);
        assert_eq!(new.boxes, config.join("boxes.ron"));
    }

    #[test]
    fn without_a_home_the_current_folder_is_used() {
        let p = Places::resolve(
            Some(Path::new("/opt/k/kaspar-teach")),
            None,
            Build::Installed,
            false,
        );
        assert!(!p.source_tree);
        assert_eq!(p.sessions, Path::new("sessions"));
        assert_eq!(p.shared, None);
    }

    #[test]
    fn a_packaged_program_under_a_target_folder_beside_a_cargo_toml_is_installed() {
        // the package's program, run where cargo built it (tools/check-deb.sh runs it so): installed
        let tree = tempfile::tempdir().unwrap();
        std::fs::write(tree.path().join("Cargo.toml"), "[package]\n").unwrap();
        let exe = tree.path().join("target/release/kaspar-teach");
        let p = Places::resolve(
            Some(&exe),
            Some(user(Path::new("/home/r"))),
            Build::Installed,
            false,
        );
        assert!(!p.source_tree);
    }

    #[test]
    fn this_test_program_is_a_source_build_whatever_its_target_folder() {
        let exe = std::env::current_exe().ok();
        assert_eq!(
            Build::of_this_program(exe.as_deref()),
            Build::Source(Path::new(env!("CARGO_MANIFEST_DIR")))
        );
        // a target folder anywhere, and no folder at all, hold no shipped files beside the program
        for elsewhere in [
            "/var/cache/cargo-target/debug/kaspar-teach",
            "/kaspar-teach",
        ] {
            assert_eq!(
                Build::of_this_program(Some(Path::new(elsewhere))),
                Build::Source(Path::new(env!("CARGO_MANIFEST_DIR"))),
                "{elsewhere}"
            );
        }
        let p = Places::of_this_program();
        assert!(p.source_tree);
        assert!(p.shipped(Path::new("robots/kaspar-3.ron")).is_some());
    }

    #[test]
    fn a_program_placed_beside_its_shipped_files_is_installed() {
        let prefix = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(prefix.path().join("share/kaspar-teach")).unwrap();
        let exe = prefix.path().join("bin/kaspar-teach");
        assert_eq!(Build::of_this_program(Some(&exe)), Build::Installed);
    }
}
