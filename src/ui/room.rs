//! The room's recording in the console: its word on the status line (`camera: ok / missing / LOST`), a line
//! under it when it was lost, and the small live preview. Drawing only: the pictures come from the
//! recording's own threads through [`crate::run::camera::CameraWatch`].

use eframe::egui::{self, Color32};

use crate::run::camera::{CameraState, CameraWatch};

const OK: Color32 = Color32::from_rgb(40, 160, 60);
const AMBER: Color32 = Color32::from_rgb(200, 120, 0);

/// How often the preview is redrawn while the room is recorded.
const PREVIEW_EVERY: std::time::Duration = std::time::Duration::from_millis(200);

/// The camera's word on the status line, with why on hover.
pub fn status_ui(ui: &mut egui::Ui, watch: &CameraWatch) {
    match watch.state() {
        CameraState::Recording => {
            ui.colored_label(OK, "camera: ok")
                .on_hover_text("the room is recorded beside the session");
        }
        CameraState::Missing(why) => {
            ui.colored_label(AMBER, "camera: missing")
                .on_hover_text(format!("the room is not recorded: {why}"));
        }
        CameraState::Lost(why) => {
            ui.colored_label(Color32::RED, "camera: LOST")
                .on_hover_text(format!("the room's recording was lost: {why}"));
        }
    }
}

/// The line under the status bar while the room is not recorded.
pub fn warning_ui(ui: &mut egui::Ui, watch: &CameraWatch) {
    match watch.state() {
        CameraState::Recording => {}
        CameraState::Missing(why) => {
            ui.colored_label(
                AMBER,
                format!("Camera: the room is not recorded ({why}). The session goes on."),
            );
        }
        CameraState::Lost(why) => {
            ui.colored_label(
                Color32::RED,
                format!("Camera lost: {why}. The session goes on; the video plays up to the loss."),
            );
        }
    }
}

/// The small live picture of the room, with the session time it came at. Its texture is kept in the
/// window's memory and uploaded once per new picture.
pub fn preview_ui(ui: &mut egui::Ui, watch: &CameraWatch) {
    ui.heading("Room");
    let state = watch.state();
    let Some(p) = watch.preview() else {
        ui.label(match state {
            CameraState::Recording => "The camera's first picture is coming",
            _ => "No picture of the room",
        });
        if state == CameraState::Recording {
            ui.ctx().request_repaint_after(PREVIEW_EVERY);
        }
        return;
    };
    let id = egui::Id::unique("room-preview");
    let ctx = ui.ctx().clone();
    let cached: Option<(u64, egui::TextureHandle)> = ctx.data(|d| d.get_temp(id));
    let texture = match cached {
        Some((n, t)) if n == p.n => t,
        cached => {
            let image = egui::ColorImage::from_rgb([p.frame.width, p.frame.height], &p.frame.rgb);
            let t = match cached {
                Some((_, mut t)) => {
                    t.set(image, egui::TextureOptions::LINEAR);
                    t
                }
                None => ctx.load_texture("room-preview", image, egui::TextureOptions::LINEAR),
            };
            ctx.data_mut(|d| d.insert_temp(id, (p.n, t.clone())));
            t
        }
    };
    #[allow(clippy::cast_precision_loss)]
    let size = egui::vec2(p.frame.width as f32, p.frame.height as f32);
    ui.add(egui::Image::new((texture.id(), size)));
    match state {
        CameraState::Recording => {
            ui.small(format!("The room, live ({:.1} s)", p.at.as_secs_f64()));
            ui.ctx().request_repaint_after(PREVIEW_EVERY);
        }
        _ => {
            ui.colored_label(
                Color32::RED,
                format!("The room's last picture ({:.1} s)", p.at.as_secs_f64()),
            );
        }
    }
}
