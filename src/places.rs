//! Where the program keeps things: the recordings, the learned button boxes, the shipped files and the guide.
//!
//! Two layouts, told apart by where the running program lies:
//! - **a source tree** (the program built by cargo, under a `target/` folder beside a `Cargo.toml`): the
//!   recordings go into `sessions/` and the learned boxes into `boxes.ron`, both in the current folder, as
//!   they always have; the shipped files are the tree's `assets/` and the guide its `docs/guide/book/`;
//! - **installed** (anywhere else, `/usr/bin` from the package among them): the recordings go into the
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

impl Places {
    /// This program's places: from where it runs and this user's folders.
    pub fn of_this_program() -> Self {
        let exe = std::env::current_exe().ok();
        let mut places = Self::resolve(
            exe.as_deref(),
            UserFolders::of_this_user(),
            Path::new(env!("CARGO_MANIFEST_DIR")),
            Path::new("boxes.ron").is_file(),
        );
        // an installed program names the current folder's file whole, in its help and its messages
        if !places.source_tree && places.boxes.is_relative() {
            places.boxes = std::path::absolute(&places.boxes).unwrap_or(places.boxes);
        }
        places
    }

    /// The places of a program at `exe`, for a user with these folders; `built_in` is the source tree the
    /// program was compiled from and `local_boxes` whether the current folder holds a `boxes.ron`.
    pub fn resolve(
        exe: Option<&Path>,
        user: Option<UserFolders>,
        built_in: &Path,
        local_boxes: bool,
    ) -> Self {
        if let Some(root) = exe.and_then(|e| source_tree_of(e, built_in)) {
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

/// The source tree holding the program at `exe`: a folder with a `Cargo.toml` whose `target/` holds it
/// (the program cargo built), or the tree it was compiled from when it lies inside it.
fn source_tree_of(exe: &Path, built_in: &Path) -> Option<PathBuf> {
    if exe.starts_with(built_in) && built_in.join("Cargo.toml").is_file() {
        return Some(built_in.to_path_buf());
    }
    exe.ancestors()
        .filter(|a| a.file_name().is_some_and(|n| n == "target"))
        .filter_map(Path::parent)
        .find(|root| root.join("Cargo.toml").is_file())
        .map(Path::to_path_buf)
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
    fn a_program_cargo_built_keeps_sessions_and_boxes_in_the_current_folder() {
        let tree = tempfile::tempdir().unwrap();
        std::fs::write(tree.path().join("Cargo.toml"), "[package]\n").unwrap();
        let exe = tree.path().join("target/release/kaspar-teach");
        let p = Places::resolve(
            Some(&exe),
            Some(user(Path::new("/home/r"))),
            Path::new("/elsewhere"),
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
            Path::new("/elsewhere"),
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
        let old = Places::resolve(Some(exe), Some(user(home.path())), Path::new("/x"), true);
        assert_eq!(old.boxes, Path::new("boxes.ron"));
        let config = home.path().join(".config/kaspar-teach");
        std::fs::create_dir_all(&config).unwrap();
        std::fs::write(config.join("boxes.ron"), "[]").unwrap();
        let new = Places::resolve(Some(exe), Some(user(home.path())), Path::new("/x"), true);
        assert_eq!(new.boxes, config.join("boxes.ron"));
    }

    #[test]
    fn without_a_home_the_current_folder_is_used() {
        let p = Places::resolve(
            Some(Path::new("/opt/k/kaspar-teach")),
            None,
            Path::new("/x"),
            false,
        );
        assert!(!p.source_tree);
        assert_eq!(p.sessions, Path::new("sessions"));
        assert_eq!(p.shared, None);
    }

    #[test]
    fn a_folder_named_target_without_a_cargo_toml_is_not_a_source_tree() {
        let dir = tempfile::tempdir().unwrap();
        let exe = dir.path().join("target/kaspar-teach");
        let p = Places::resolve(
            Some(&exe),
            Some(user(Path::new("/home/r"))),
            Path::new("/x"),
            false,
        );
        assert!(!p.source_tree);
    }

    #[test]
    fn this_test_program_runs_from_its_source_tree() {
        let p = Places::of_this_program();
        assert!(p.source_tree);
        assert!(p.shipped(Path::new("robots/kaspar-3.ron")).is_some());
    }
}
