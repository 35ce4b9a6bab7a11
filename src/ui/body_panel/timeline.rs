//! A gesture drawn in time: its keyframes as a strip whose edges drag (the time to reach a pose, its hold),
//! and the joints' curves as planned and as the preview on the simulated Kaspar read them back.

use super::*;
use crate::robot::body::keyframes::GesturePlan;

impl BodyPanel {
    pub(super) fn curves_ui(&self, ui: &mut egui::Ui, planned: &GesturePlan) {
        let samples = self.preview.as_ref().map(Preview::state);
        // the panel scrolls over it: the plot neither zooms nor pans, it always shows the whole gesture
        egui_plot::Plot::new("gesture-curves")
            .height(170.0)
            .allow_scroll(false)
            .allow_zoom(false)
            .allow_drag(false)
            .allow_boxed_zoom(false)
            .legend(egui_plot::Legend::default())
            .x_axis_label("s")
            .y_axis_label("deg")
            .show(ui, |plot| {
                for (joint, pts) in &planned.curves {
                    plot.line(
                        egui_plot::Line::new(format!("{joint} planned"), pts.clone())
                            .style(egui_plot::LineStyle::dashed_loose()),
                    );
                }
                for (joint, pts) in samples.iter().flat_map(|s| &s.samples) {
                    plot.line(egui_plot::Line::new(
                        format!("{joint} previewed"),
                        pts.clone(),
                    ));
                }
            });
    }
}

/// The keyframes on a time axis: each a move (darker) and a hold; the end of a move or of a hold drags.
pub(super) fn timeline_ui(ui: &mut egui::Ui, steps: &mut [GestureStep], planned: &GesturePlan) {
    let width = ui.available_width().min(640.0);
    let (rect, _) = ui.allocate_exact_size(egui::vec2(width, 34.0), egui::Sense::hover());
    let total = planned.total_s.max(1.0) * 1.1;
    let x_of = |t: f64| rect.left() + (t / total) as f32 * rect.width();
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 3.0, egui::Color32::from_gray(235));
    for (k, (kf, step)) in planned.keyframes.iter().zip(steps.iter_mut()).enumerate() {
        let moved = egui::Rect::from_x_y_ranges(
            x_of(kf.start_s)..=x_of(kf.start_s + kf.move_s),
            rect.top() + 4.0..=rect.bottom() - 4.0,
        );
        let held = egui::Rect::from_x_y_ranges(
            moved.right()..=x_of(kf.start_s + kf.move_s + kf.hold_s),
            moved.y_range(),
        );
        let color = if kf.slowed.is_empty() {
            egui::Color32::from_rgb(70, 120, 200)
        } else {
            egui::Color32::from_rgb(220, 120, 30)
        };
        painter.rect_filled(moved, 2.0, color);
        painter.rect_filled(held, 2.0, color.gamma_multiply(0.4));
        painter.text(
            moved.left_center() + egui::vec2(3.0, 0.0),
            egui::Align2::LEFT_CENTER,
            format!("{}", k + 1),
            egui::FontId::proportional(12.0),
            egui::Color32::WHITE,
        );
        let per_px = total / f64::from(rect.width());
        for (edge, is_move) in [(moved.right(), true), (held.right(), false)] {
            let handle = egui::Rect::from_center_size(
                egui::pos2(edge, rect.center().y),
                egui::vec2(8.0, rect.height()),
            );
            let r = ui
                .interact(
                    handle,
                    ui.scope_id().with(("kf-edge", k, is_move)),
                    egui::Sense::drag(),
                )
                .on_hover_cursor(egui::CursorIcon::ResizeHorizontal);
            let dx = f64::from(r.drag_delta().x) * per_px;
            if dx != 0.0 {
                if is_move {
                    let m =
                        (step.move_s.unwrap_or(kf.move_s) + dx).clamp(0.0, super::MAX_KEYFRAME_S);
                    step.move_s = (m > 0.0).then_some(m);
                } else {
                    step.hold_s = (step.hold_s + dx).clamp(0.0, super::MAX_KEYFRAME_S);
                }
            }
        }
    }
}
