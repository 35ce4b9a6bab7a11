//! The live view: what Kaspar will do next, the Q-table, the choice probabilities, the entropy gauge and
//! plot, and the presses as they arrive. Drawing only: it reads a snapshot and changes nothing.

use eframe::egui::{self, Color32, RichText, Sense, Stroke, StrokeKind, vec2};
use egui_plot::{HLine, Line, Plot, PlotPoints, Points};

use crate::game::Feedback;
use crate::view::Snapshot;

/// The width from which the Q-table and the entropy stand side by side.
const SIDE_BY_SIDE: f32 = 880.0;

pub fn learner_view(ui: &mut egui::Ui, s: &Snapshot) {
    next_panel(ui, s);
    ui.separator();
    // side by side where both fit (the Q-table is about 430 points wide), else one under the other (the
    // review beside its video, a narrow window)
    if ui.available_width() >= SIDE_BY_SIDE {
        ui.columns(2, |cols| {
            q_table(&mut cols[0], s);
            cols[0].add_space(6.0);
            probabilities(&mut cols[0], s);
            entropy_gauge(&mut cols[1], s);
            cols[1].add_space(6.0);
            entropy_plot(&mut cols[1], s);
        });
    } else {
        q_table(ui, s);
        ui.add_space(6.0);
        probabilities(ui, s);
        ui.add_space(6.0);
        entropy_gauge(ui, s);
        ui.add_space(6.0);
        entropy_plot(ui, s);
    }
    ui.separator();
    presses(ui, s);
}

fn next_panel(ui: &mut egui::Ui, s: &Snapshot) {
    ui.horizontal(|ui| {
        ui.label(
            RichText::new(format!(
                "Round {}  ·  problem {}  ·  trial {}  ·  {} trials in all",
                s.round, s.problem, s.trial, s.total_trials
            ))
            .size(15.0),
        );
        ui.separator();
        ui.label(
            RichText::new(format!("Kaspar is {}", s.state))
                .size(15.0)
                .strong(),
        );
    });
    match &s.next {
        Some(n) => {
            let mut head = format!("Location {}: {}", n.location + 1, s.toys[n.toy]);
            if n.overridden {
                head.push_str(&format!(
                    "  (overridden; the learner chose {})",
                    s.toys[n.proposed]
                ));
            }
            ui.label(RichText::new(head).size(24.0).strong());
            ui.label(
                RichText::new(format!("\u{201c}{}\u{201d}", n.sentence))
                    .size(22.0)
                    .italics(),
            );
            if n.awaiting_go {
                let wait = match s.countdown_s {
                    Some(c) => format!("goes by itself in {c:.1} s unless vetoed"),
                    None => "waits for Go".to_string(),
                };
                ui.colored_label(
                    Color32::from_rgb(200, 120, 0),
                    RichText::new(wait).size(16.0),
                );
            }
        }
        None if s.finished => {
            ui.label(RichText::new("The game has ended.").size(24.0));
        }
        None => {
            ui.label(RichText::new(format!("Location {}: deciding…", s.location + 1)).size(24.0));
        }
    }
}

/// Blue for negative, white for zero, green for positive values.
fn heat(v: f64) -> Color32 {
    let x = v.clamp(-1.0, 1.0) as f32;
    let lerp = |a: u8, b: u8, t: f32| (a as f32 + (b as f32 - a as f32) * t) as u8;
    if x >= 0.0 {
        Color32::from_rgb(lerp(250, 40, x), lerp(250, 170, x), lerp(250, 70, x))
    } else {
        Color32::from_rgb(lerp(250, 60, -x), lerp(250, 110, -x), lerp(250, 210, -x))
    }
}

fn q_table(ui: &mut egui::Ui, s: &Snapshot) {
    ui.label(RichText::new("Q-table (locations × toys)").strong());
    let cell = vec2(62.0, 28.0);
    egui::Grid::new("q_table")
        .spacing(vec2(2.0, 2.0))
        .show(ui, |ui| {
            ui.label("");
            for t in &s.toys {
                ui.label(RichText::new(t).small());
            }
            ui.end_row();
            for (l, row) in s.q.iter().enumerate() {
                let current = l == s.location && !s.finished;
                let name = RichText::new(format!("loc {}", l + 1));
                ui.label(if current { name.strong() } else { name });
                for (t, v) in row.iter().enumerate() {
                    let (rect, response) = ui.allocate_exact_size(cell, Sense::hover());
                    // readable by screen readers and the tests: "Q loc 1 pig: -0.60"
                    let text = format!("Q loc {} {}: {v:+.2}", l + 1, s.toys[t]);
                    response
                        .widget_info(|| egui::WidgetInfo::labeled(egui::Role::Label, true, &text));
                    let painter = ui.painter();
                    painter.rect_filled(rect, 3.0, heat(*v));
                    if current {
                        painter.rect_stroke(
                            rect,
                            3.0,
                            Stroke::new(1.5, Color32::from_rgb(60, 60, 60)),
                            StrokeKind::Inside,
                        );
                    }
                    if s.last_update == Some((l, t)) {
                        painter.rect_stroke(
                            rect,
                            3.0,
                            Stroke::new(3.0, Color32::from_rgb(230, 130, 0)),
                            StrokeKind::Inside,
                        );
                    }
                    painter.text(
                        rect.center(),
                        egui::Align2::CENTER_CENTER,
                        format!("{v:+.2}"),
                        egui::FontId::monospace(13.0),
                        Color32::BLACK,
                    );
                }
                ui.end_row();
            }
        });
    ui.small("current location outlined, last update in orange");
}

fn probabilities(ui: &mut egui::Ui, s: &Snapshot) {
    ui.label(
        RichText::new(format!(
            "Choice probabilities at location {}",
            s.location + 1
        ))
        .strong(),
    );
    for (t, p) in s.p.iter().enumerate() {
        ui.horizontal(|ui| {
            ui.add_sized(vec2(70.0, 18.0), egui::Label::new(&s.toys[t]));
            let (rect, _) = ui.allocate_exact_size(vec2(220.0, 16.0), Sense::hover());
            let painter = ui.painter();
            painter.rect_filled(rect, 2.0, Color32::from_gray(225));
            let mut bar = rect;
            bar.set_width(rect.width() * *p as f32);
            painter.rect_filled(bar, 2.0, Color32::from_rgb(70, 120, 200));
            ui.label(format!("{p:.3}"));
        });
    }
}

fn entropy_gauge(ui: &mut egui::Ui, s: &Snapshot) {
    ui.label(RichText::new("Uncertainty (entropy, bits)").strong());
    let width = ui.available_width().min(420.0);
    let (rect, _) = ui.allocate_exact_size(vec2(width, 50.0), Sense::hover());
    let painter = ui.painter();
    let max = s.max_entropy_bits.max(1e-9);
    let x = |h: f64| rect.left() + (h / max).clamp(0.0, 1.0) as f32 * rect.width();
    let bar = egui::Rect::from_min_max(
        rect.left_top() + vec2(0.0, 4.0),
        rect.right_bottom() - vec2(0.0, 18.0),
    );
    painter.rect_filled(bar, 3.0, Color32::from_gray(225));
    let mut fill = bar;
    fill.set_right(x(s.entropy_bits));
    painter.rect_filled(fill, 3.0, Color32::from_rgb(210, 140, 40));
    for (threshold, _) in &s.speech.levels {
        if *threshold > 0.0 {
            let tx = x(*threshold);
            painter.line_segment(
                [
                    egui::pos2(tx, bar.top() - 3.0),
                    egui::pos2(tx, bar.bottom() + 3.0),
                ],
                Stroke::new(2.0, ui.visuals().text_color()),
            );
            painter.text(
                egui::pos2(tx, rect.bottom()),
                egui::Align2::CENTER_BOTTOM,
                format!("{threshold}"),
                egui::FontId::proportional(12.0),
                ui.visuals().text_color(),
            );
        }
    }
    painter.text(
        egui::pos2(rect.right(), rect.bottom()),
        egui::Align2::RIGHT_BOTTOM,
        format!("{max:.3}"),
        egui::FontId::proportional(12.0),
        ui.visuals().text_color(),
    );
    painter.text(
        egui::pos2(rect.left(), rect.bottom()),
        egui::Align2::LEFT_BOTTOM,
        "0",
        egui::FontId::proportional(12.0),
        ui.visuals().text_color(),
    );
    ui.label(RichText::new(format!("{:.3} bits", s.entropy_bits)).size(16.0));
    let toy = s.next.as_ref().and_then(|n| s.toys.get(n.toy));
    let text = s.speech.will_say(toy.map(String::as_str));
    ui.label(
        RichText::new(format!("will say: \u{201c}{text}\u{201d}"))
            .size(16.0)
            .strong(),
    );
    if !s.speech.says_uncertainty {
        ui.label("this arm says no uncertainty: the question alone");
    }
}

fn entropy_plot(ui: &mut egui::Ui, s: &Snapshot) {
    ui.label(RichText::new("Entropy before each trial").strong());
    let pts: Vec<[f64; 2]> = s
        .entropy_history
        .iter()
        .enumerate()
        .map(|(i, h)| [(i + 1) as f64, *h])
        .collect();
    Plot::new("entropy_history")
        .height(170.0)
        .include_y(0.0)
        .include_y(s.max_entropy_bits)
        .include_x(1.0)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .x_axis_label("trial")
        .y_axis_label("bits")
        .show(ui, |plot| {
            for (threshold, _) in &s.speech.levels {
                if *threshold > 0.0 {
                    plot.hline(HLine::new("threshold", *threshold).color(Color32::GRAY));
                }
            }
            plot.line(Line::new("entropy", PlotPoints::from(pts.clone())));
            plot.points(Points::new("trials", PlotPoints::from(pts)).radius(3.0));
        });
}

/// How many presses the list shows: the newest, so a frame's work does not grow with the session.
const PRESSES_SHOWN: usize = 12;

fn presses(ui: &mut egui::Ui, s: &Snapshot) {
    let earlier = s.presses_total.saturating_sub(PRESSES_SHOWN);
    ui.label(RichText::new(format!("Presses ({} in all)", s.presses_total)).strong());
    if earlier > 0 {
        ui.small(format!("… {earlier} earlier presses are in the timeline"));
    }
    let start = s.presses.len().saturating_sub(PRESSES_SHOWN);
    for p in &s.presses[start..] {
        let (text, color) = match p.value {
            Feedback::Green => ("GREEN", Color32::from_rgb(30, 150, 60)),
            Feedback::Red => ("RED", Color32::from_rgb(190, 40, 40)),
        };
        ui.horizontal(|ui| {
            ui.monospace(format!("{:7.1}s", p.t_s));
            ui.colored_label(color, RichText::new(text).strong());
            ui.label(format!("from {:?}", p.source));
            if !p.accepted {
                ui.colored_label(Color32::GRAY, format!("ignored: {}", p.note));
            } else if p.note.starts_with("probable") {
                ui.colored_label(
                    Color32::from_rgb(220, 100, 0),
                    RichText::new(&p.note).strong(),
                );
            } else if !p.note.is_empty() {
                ui.label(&p.note);
            }
        });
    }
    for w in s.warnings.iter().rev().take(3) {
        ui.colored_label(Color32::from_rgb(200, 120, 0), w);
    }
}
