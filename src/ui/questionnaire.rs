//! The Questionnaire panel (section 6.3 of the paper), before Start and after the end of a session: the
//! group's children by pseudonymous code, and each item with five large smiley faces (drawn with egui's
//! shapes, the anchor word under each) to tap on a touch screen turned towards the child, or keys 1-5 for a
//! researcher typing from paper; 0 (or "No answer") records that the child did not answer, which is missing,
//! never a middle value. Each answer goes at once to the answers' side file, flushed. Answers entered before
//! a session has a recording wait in `unstarted.answers.ron` in the sessions folder (so a crash loses none of
//! them) and move beside the recording when the session starts.

use std::path::{Path, PathBuf};

use eframe::egui::{self, Align2, Color32, FontId, Key, RichText, Sense, Stroke, StrokeKind, vec2};

use crate::questionnaire::{Answer, Item, Kind, Phase, Questionnaire, is_child_code};
use crate::stats::questionnaire::ItemStats;
use crate::timeline::answers::Answers;

/// The side file of the answers given before a session started, in the sessions folder.
pub const UNSTARTED: &str = "unstarted.answers.ron";

/// The faces' colours, from very unhappy to very happy.
const FACE_FILL: [Color32; 5] = [
    Color32::from_rgb(240, 120, 105),
    Color32::from_rgb(247, 175, 115),
    Color32::from_rgb(248, 220, 110),
    Color32::from_rgb(190, 222, 120),
    Color32::from_rgb(125, 205, 125),
];
const INK: Color32 = Color32::from_rgb(50, 45, 40);
const CHOSEN: Color32 = Color32::from_rgb(40, 90, 200);

/// One questionnaire being entered: before or after, where the answers go, and where the entry is.
pub struct Entry {
    pub phase: Phase,
    pub path: PathBuf,
    pub answers: Answers,
    /// The child and the item (among those asked in this phase) the keys answer.
    pub child: usize,
    pub item: usize,
    pub message: Option<String>,
    /// Not drawn yet: the first drawing goes to the first question not answered (after a crash, where the
    /// entry stopped).
    fresh: bool,
}

/// The codes in the children field, in order, and the first entry that is not a code.
pub fn parse_codes(text: &str) -> (Vec<String>, Option<String>) {
    let mut codes: Vec<String> = Vec::new();
    let mut bad = None;
    for c in text.split(|c: char| c == ',' || c.is_whitespace()) {
        let c = c.trim();
        if c.is_empty() || codes.iter().any(|k| k == c) {
            continue;
        }
        if is_child_code(c) {
            codes.push(c.to_string());
        } else if bad.is_none() {
            bad = Some(c.to_string());
        }
    }
    (codes, bad)
}

/// How an answer reads: a Likert value with its anchor, an option's name, or that the child did not answer.
pub fn value_text(item: &Item, value: Option<u8>) -> String {
    match (value, &item.kind) {
        (None, _) => "no answer".into(),
        (Some(v), Kind::Likert5 { anchors }) => match anchors.get((v as usize).wrapping_sub(1)) {
            Some(a) => format!("{v} {a}"),
            None => format!("{v} (not on the scale)"),
        },
        (Some(v), Kind::Choice { options }) => options
            .get(v as usize)
            .cloned()
            .unwrap_or_else(|| format!("{v} (not an option)")),
    }
}

impl Entry {
    /// Opens the answers kept in `path` (none yet is none).
    pub fn open(phase: Phase, path: PathBuf) -> Self {
        let (answers, message) = match Answers::load(&path) {
            Ok(a) => {
                let m = (!a.warnings.is_empty()).then(|| a.warnings.join("\n"));
                (a, m)
            }
            Err(e) => (
                Answers::default(),
                Some(format!(
                    "the answers kept so far could not be read: {}",
                    crate::files::chain(&e)
                )),
            ),
        };
        Self {
            phase,
            path,
            answers,
            child: 0,
            item: 0,
            message,
            fresh: true,
        }
    }

    /// The children who answered anything here, in the order they first did.
    pub fn children_answered(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for a in &self.answers.answers {
            if !out.contains(&a.child) {
                out.push(a.child.clone());
            }
        }
        out
    }

    /// The latest answer of `child` to `item` in this phase: `None` if not yet asked, `Some(None)` if the
    /// child did not answer.
    pub fn current(&self, child: &str, item: &str) -> Option<Option<u8>> {
        self.answers
            .answers
            .iter()
            .rev()
            .find(|a| a.child == child && a.item == item && a.phase == self.phase)
            .map(|a| a.value)
    }

    /// Records an answer of the current child to the current item, and moves on to the next item (after
    /// the last, to the next child).
    fn answer(&mut self, codes: &[String], items: &[&Item], value: Option<u8>) {
        let (Some(child), Some(item)) = (codes.get(self.child), items.get(self.item)) else {
            return;
        };
        if value.is_some_and(|v| !item.takes(v)) {
            return;
        }
        let mut a = Answer::new(child, &item.key, self.phase, value);
        a.time = humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
        match self.answers.add(&self.path, a) {
            Ok(()) => {
                self.message = None;
                if self.item + 1 < items.len() {
                    self.item += 1;
                } else if self.child + 1 < codes.len() {
                    self.child += 1;
                    self.item = 0;
                }
            }
            Err(e) => {
                self.message = Some(format!(
                    "the answer was NOT saved: {}",
                    crate::files::chain(&e)
                ));
            }
        }
    }
}

/// Moves the answers given before a session started beside its recording. Nothing to move is no error.
pub fn move_unstarted(sessions_dir: &Path, timeline: &Path) -> std::io::Result<bool> {
    let from = sessions_dir.join(UNSTARTED);
    if !from.exists() {
        return Ok(false);
    }
    let to = Answers::path_for(timeline);
    if to.exists() {
        // never over answers already there: the waiting ones are added to them, one line each
        let waiting = Answers::load(&from).map_err(std::io::Error::other)?;
        let mut there = Answers::default();
        for a in waiting.answers {
            there.add(&to, a).map_err(std::io::Error::other)?;
        }
        std::fs::remove_file(&from)?;
    } else {
        std::fs::rename(&from, &to)?;
    }
    Ok(true)
}

/// One of the five faces: a circle with eyes and a mouth from a frown (1) to a smile (5), its anchor word
/// under it, and the value in a corner. The widget's label (for a screen reader and the tests) is
/// "face V: anchor".
fn face(ui: &mut egui::Ui, value: u8, anchor: &str, chosen: bool) -> egui::Response {
    let (rect, response) = ui.allocate_exact_size(vec2(118.0, 158.0), Sense::click());
    let label = format!("face {value}: {anchor}");
    response.widget_info(|| egui::WidgetInfo::selected(egui::Role::Button, true, chosen, &label));
    if !ui.is_rect_visible(rect) {
        return response;
    }
    let p = ui.painter();
    if chosen {
        p.rect_filled(rect, 14.0, Color32::from_rgb(214, 228, 255));
        p.rect_stroke(rect, 14.0, Stroke::new(4.0, CHOSEN), StrokeKind::Inside);
    } else if response.hovered() {
        p.rect_filled(rect, 14.0, Color32::from_gray(236));
    }
    let c = rect.center_top() + vec2(0.0, 62.0);
    let r = 48.0;
    let fill = FACE_FILL[(value as usize).clamp(1, 5) - 1];
    p.circle(c, r, fill, Stroke::new(3.0, INK));
    for dx in [-17.0, 17.0] {
        p.circle_filled(c + vec2(dx, -14.0), 6.0, INK);
    }
    // the mouth: a parabola whose bend goes from a frown to a smile, centred on the same height
    let bend = (value as f32 - 3.0) / 2.0;
    let mouth: Vec<egui::Pos2> = (0..=20)
        .map(|i| {
            let x = -24.0 + 48.0 * i as f32 / 20.0;
            let u = x / 24.0;
            c + vec2(x, 20.0 + bend * (13.0 * (1.0 - u * u) - 6.5))
        })
        .collect();
    p.add(egui::Shape::line(mouth, Stroke::new(4.0, INK)));
    p.text(
        rect.left_top() + vec2(10.0, 8.0),
        Align2::LEFT_TOP,
        value.to_string(),
        FontId::proportional(15.0),
        Color32::from_gray(110),
    );
    p.text(
        rect.center_bottom() - vec2(0.0, 22.0),
        Align2::CENTER_CENTER,
        anchor,
        FontId::proportional(17.0),
        INK,
    );
    response
}

/// A choice's option: a large button with its name.
fn option(ui: &mut egui::Ui, name: &str, chosen: bool) -> egui::Response {
    let mut b = egui::Button::new(RichText::new(name).size(30.0)).min_size(vec2(200.0, 110.0));
    if chosen {
        b = b
            .fill(Color32::from_rgb(214, 228, 255))
            .stroke(Stroke::new(4.0, CHOSEN));
    }
    ui.add(b)
}

/// Draws the panel; returns true when the researcher closes it.
/// The Questionnaire panel: the children's codes, then one question at a time for each child, and every
/// answer so far in a table. True when the researcher closes it.
pub fn entry_ui(
    ui: &mut egui::Ui,
    e: &mut Entry,
    q: &Questionnaire,
    children: &mut String,
) -> bool {
    let mut close = false;
    ui.horizontal(|ui| {
        ui.heading(match e.phase {
            Phase::Pre => "Questionnaire: before playing",
            Phase::Post => "Questionnaire: after playing",
        });
        close = ui.button("Close questionnaire").clicked();
    });
    ui.small(format!("answers kept in {}", e.path.display()));
    ui.horizontal(|ui| {
        let l = ui.label("Children's codes");
        ui.add(
            egui::TextEdit::singleline(children)
                .hint_text("C1 C2 C3")
                .desired_width(220.0),
        )
        .labelled_by(l.id);
        ui.small("codes such as C1 C2 C3, never names");
    });
    let (codes, bad) = parse_codes(children);
    if let Some(b) = bad {
        ui.colored_label(
            Color32::RED,
            format!(
                "\"{b}\" is not a code: a code has letters and digits (C1, C2, ...), never a name"
            ),
        );
    }
    if let Some(m) = &e.message {
        ui.colored_label(Color32::RED, m);
    }
    let items: Vec<&Item> = q
        .items
        .iter()
        .filter(|i| i.asked.includes(e.phase))
        .collect();
    if codes.is_empty() || items.is_empty() {
        ui.label(if items.is_empty() {
            "No item of this questionnaire is asked now."
        } else {
            "Enter the children's codes to begin."
        });
        return close;
    }
    if std::mem::take(&mut e.fresh) {
        let open = codes.iter().enumerate().find_map(|(c, code)| {
            items
                .iter()
                .position(|it| e.current(code, &it.key).is_none())
                .map(|i| (c, i))
        });
        if let Some((c, i)) = open {
            (e.child, e.item) = (c, i);
        }
    }
    e.child = e.child.min(codes.len() - 1);
    e.item = e.item.min(items.len() - 1);
    if let Some(v) = question_ui(ui, e, &codes, &items) {
        e.answer(&codes, &items, v);
    }
    answers_ui(ui, e, &codes, &items);
    close
}

/// The child tabs and the question of the child chosen, with its buttons and keys; the answer given, if
/// one was (`Some(None)`: no answer).
fn question_ui(
    ui: &mut egui::Ui,
    e: &mut Entry,
    codes: &[String],
    items: &[&Item],
) -> Option<Option<u8>> {
    ui.horizontal(|ui| {
        ui.label("Child");
        for (i, c) in codes.iter().enumerate() {
            let done = items
                .iter()
                .filter(|it| e.current(c, &it.key).is_some())
                .count();
            let text = RichText::new(format!("{c} ({done}/{})", items.len())).size(18.0);
            if ui.selectable_label(e.child == i, text).clicked() {
                e.child = i;
                e.item = 0;
            }
        }
    });
    ui.separator();
    let child = codes[e.child].clone();
    let item = items[e.item];
    let now = e.current(&child, &item.key);
    ui.label(
        RichText::new(format!(
            "{child}, question {} of {}",
            e.item + 1,
            items.len()
        ))
        .size(16.0),
    );
    ui.label(RichText::new(&item.text).size(28.0).strong());
    ui.add_space(8.0);
    let mut chosen = None;
    ui.horizontal(|ui| match &item.kind {
        Kind::Likert5 { anchors } => {
            for (v, a) in (1u8..=5).zip(anchors) {
                if face(ui, v, a, now == Some(Some(v))).clicked() {
                    chosen = Some(Some(v));
                }
            }
        }
        Kind::Choice { options } => {
            for (v, name) in (0u8..).zip(options) {
                if option(ui, name, now == Some(Some(v))).clicked() {
                    chosen = Some(Some(v));
                }
            }
        }
    });
    ui.add_space(6.0);
    ui.horizontal(|ui| {
        let no = egui::Button::new(RichText::new("No answer").size(18.0))
            .selected(now == Some(None))
            .min_size(vec2(130.0, 36.0));
        if ui.add(no).clicked() {
            chosen = Some(None);
        }
        if ui
            .add_enabled(e.item > 0, egui::Button::new("Previous question"))
            .clicked()
        {
            e.item -= 1;
        }
        if ui
            .add_enabled(e.item + 1 < items.len(), egui::Button::new("Next question"))
            .clicked()
        {
            e.item += 1;
        }
    });
    ui.small("Keys: 1-5 answer (1 is the first option of a choice), 0 no answer, the left and right arrows move between the questions");
    question_keys(ui, e, item, items.len()).or(chosen)
}

/// The question's keys (unless a text field has them): 1-5 answer, 0 no answer, the arrows move.
fn question_keys(ui: &egui::Ui, e: &mut Entry, item: &Item, items: usize) -> Option<Option<u8>> {
    if ui.ctx().egui_wants_keyboard_input() {
        return None;
    }
    let mut chosen = None;
    let keys = [Key::Num1, Key::Num2, Key::Num3, Key::Num4, Key::Num5];
    for (k, key) in keys.into_iter().enumerate() {
        if ui.input(|i| i.key_pressed(key)) {
            let v = match item.kind {
                Kind::Likert5 { .. } => k as u8 + 1,
                Kind::Choice { .. } => k as u8,
            };
            if item.takes(v) {
                chosen = Some(Some(v));
            }
        }
    }
    if ui.input(|i| i.key_pressed(Key::Num0)) {
        chosen = Some(None);
    }
    if ui.input(|i| i.key_pressed(Key::ArrowLeft)) && e.item > 0 {
        e.item -= 1;
    }
    if ui.input(|i| i.key_pressed(Key::ArrowRight)) && e.item + 1 < items {
        e.item += 1;
    }
    chosen
}

/// Every answer so far: a row per child, a column per item; a cell chooses that question.
fn answers_ui(ui: &mut egui::Ui, e: &mut Entry, codes: &[String], items: &[&Item]) {
    ui.separator();
    egui::Grid::new("questionnaire-answers")
        .striped(true)
        .show(ui, |ui| {
            ui.strong("");
            for it in items {
                ui.strong(&it.key);
            }
            ui.end_row();
            for (ci, c) in codes.iter().enumerate() {
                ui.strong(c);
                for (ii, it) in items.iter().enumerate() {
                    let text = match e.current(c, &it.key) {
                        None => "·".to_string(),
                        Some(v) => value_text(it, v),
                    };
                    let here = ci == e.child && ii == e.item;
                    let cell = ui.selectable_label(here, &text);
                    // read out (and found by the tests) with the child and the item
                    let label = format!("{c} {}: {text}", it.key);
                    cell.widget_info(|| {
                        egui::WidgetInfo::selected(egui::Role::Button, true, here, &label)
                    });
                    if cell.clicked() {
                        e.child = ci;
                        e.item = ii;
                    }
                }
                ui.end_row();
            }
        });
}

/// The questionnaires' numbers as a table: per item and phase n, missing, mean, SD and median, and the
/// paired test.
pub fn stats_table(ui: &mut egui::Ui, id: &str, items: &[ItemStats]) {
    let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.2}"));
    egui::Grid::new(id).striped(true).show(ui, |ui| {
        for h in [
            "item", "phase", "n", "missing", "mean", "SD", "median", "test",
        ] {
            ui.strong(h);
        }
        ui.end_row();
        for i in items {
            for (k, p) in i.phases.iter().enumerate() {
                ui.label(if k == 0 { i.item.as_str() } else { "" });
                let phase = match p.phase {
                    Phase::Pre => "before",
                    Phase::Post => "after",
                };
                ui.label(phase);
                ui.label(p.n.to_string());
                ui.label(p.missing.to_string());
                ui.label(format!("{} {phase} mean {}", i.item, f(p.mean)));
                ui.label(f(p.sd));
                ui.label(f(p.median));
                let test = if k + 1 < i.phases.len() {
                    String::new()
                } else if let Some(w) = &i.signed_rank {
                    format!("signed-rank: {} pairs, z = {:.2}, p = {:.3}", w.n, w.z, w.p)
                } else if let Some(m) = &i.mcnemar {
                    format!("McNemar: b = {}, c = {}, p = {:.3}", m.b, m.c, m.p)
                } else {
                    String::new()
                };
                ui.label(test);
                ui.end_row();
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_split_checked_and_kept_once() {
        let (codes, bad) = parse_codes("C1, C2 C2  C3");
        assert_eq!(codes, ["C1", "C2", "C3"]);
        assert_eq!(bad, None);
        let (codes, bad) = parse_codes("C1 Anna-Smith C2");
        assert_eq!(codes, ["C1", "C2"]);
        assert_eq!(bad.as_deref(), Some("Anna-Smith"));
    }

    #[test]
    fn answers_waiting_for_a_session_move_beside_its_recording() {
        let dir = tempfile::tempdir().unwrap();
        let waiting = dir.path().join(UNSTARTED);
        let mut a = Answers::default();
        a.add(&waiting, Answer::new("C1", "fun", Phase::Pre, Some(2)))
            .unwrap();
        let session = dir.path().join("S1.ron");
        assert!(move_unstarted(dir.path(), &session).unwrap());
        assert!(!waiting.exists());
        let moved = Answers::load(&Answers::path_for(&session)).unwrap();
        assert_eq!(moved.answers.len(), 1);
        // a second batch joins the first rather than replacing it
        a.add(&waiting, Answer::new("C2", "fun", Phase::Pre, None))
            .unwrap();
        assert!(move_unstarted(dir.path(), &session).unwrap());
        let moved = Answers::load(&Answers::path_for(&session)).unwrap();
        assert_eq!(moved.answers.len(), 2);
        assert!(!move_unstarted(dir.path(), &session).unwrap());
    }
}
