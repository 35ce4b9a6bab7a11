//! What the window shares with the desktop: its icon, and the guide the Help menu opens.

use eframe::egui;

/// A window of the program: its title, its desktop id (the desktop entry's `StartupWMClass`), its icon and
/// its first size.
pub(crate) fn window_options(title: &str) -> eframe::NativeOptions {
    eframe::NativeOptions {
        viewport: with_icon(
            egui::ViewportBuilder::default()
                .with_title(title)
                .with_app_id("kaspar-teach")
                .with_inner_size([1280.0, 820.0]),
        ),
        ..Default::default()
    }
}

/// The program's icon on a window (the desktop entry's, drawn in `assets/icons/`); a window without it when
/// it cannot be read.
fn with_icon(viewport: egui::ViewportBuilder) -> egui::ViewportBuilder {
    match eframe::icon_data::from_png_bytes(include_bytes!(
        "../../assets/icons/hicolor/64x64/apps/kaspar-teach.png"
    )) {
        Ok(icon) => viewport.with_icon(icon),
        Err(e) => {
            tracing::warn!("the window's icon: {e}");
            viewport
        }
    }
}

impl super::ConsoleApp {
    /// The Help menu: the guide (opened in the desktop's browser), where the recordings go, and the version.
    pub(super) fn help_menu(&self, ui: &mut egui::Ui) {
        // where the guide would be, found once (not at each frame the menu is open)
        static GUIDE: std::sync::OnceLock<Option<std::path::PathBuf>> = std::sync::OnceLock::new();
        let guide = GUIDE.get_or_init(|| crate::places::Places::of_this_program().guide);
        if let Some(page) = guide.as_deref().filter(|g| g.is_file()) {
            if ui
                .button("User guide")
                .on_hover_text(page.display().to_string())
                .clicked()
            {
                ui.ctx().open_url(egui::OpenUrl::new_tab(file_url(page)));
                ui.close();
            }
            // where it is, for a desktop with no browser to open it in
            ui.weak(page.display().to_string());
        } else {
            let why = match guide {
                Some(page) if page.ends_with("book/index.html") => format!(
                    "the guide is not built in this source tree: mdbook build docs/guide (it would be {})",
                    page.display()
                ),
                Some(page) => format!("the guide is not installed: {} is missing", page.display()),
                None => "the guide is installed with the package".to_string(),
            };
            ui.add_enabled(false, egui::Button::new("User guide"))
                .on_disabled_hover_text(why);
        }
        ui.separator();
        ui.label(recordings_go_into(&self.defaults.sessions_dir));
        ui.label(format!(
            "kaspar-teach {} ({})",
            env!("CARGO_PKG_VERSION"),
            env!("KASPAR_TEACH_COMMIT")
        ));
    }
}

/// Where the recordings go, said whole (`sessions` run from a source tree is the current folder's).
pub(super) fn recordings_go_into(dir: &std::path::Path) -> String {
    let whole = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
    format!("Recordings go into {}", whole.display())
}

/// A `file://` address of an absolute path, its bytes outside the unreserved ones and `/` percent-encoded.
fn file_url(path: &std::path::Path) -> String {
    use std::os::unix::ffi::OsStrExt;
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut url = String::from("file://");
    for &b in absolute.as_os_str().as_bytes() {
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            url.push(char::from(b));
        } else {
            url.push_str(&format!("%{b:02X}"));
        }
    }
    url
}

/// Runs a window until it closes. The windowing library panics when its window is destroyed from outside
/// (or its display goes away): that comes back as [`WindowError::Lost`], after the exit path stopped the
/// robot and ended the recording ([`crate::exit::install`]). Any other panic goes on as the crash it is.
pub fn run_window(f: impl FnOnce() -> Result<(), eframe::Error>) -> Result<(), super::WindowError> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(ran) => ran.map_err(super::WindowError::from),
        Err(payload) if crate::exit::window_lost() => Err(super::WindowError::Lost(
            crate::exit::panic_message(payload.as_ref()),
        )),
        Err(payload) => std::panic::resume_unwind(payload),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_guides_address_encodes_what_a_url_cannot_hold() {
        assert_eq!(
            super::file_url(std::path::Path::new(
                "/usr/share/doc/kaspar-teach/guide/index.html"
            )),
            "file:///usr/share/doc/kaspar-teach/guide/index.html"
        );
        assert_eq!(
            super::file_url(std::path::Path::new("/home/a b/é.html")),
            "file:///home/a%20b/%C3%A9.html"
        );
    }
}
