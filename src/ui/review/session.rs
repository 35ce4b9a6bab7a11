//! One recorded session under review: the timeline bar, playback, seeking, notes and bookmarks, and the
//! console's panels at the cursor.

use super::*;

/// One session under review: the cursor, playback and the view at the cursor.
pub struct SessionReview {
    pub review: Review,
    /// The cursor, µs since the session started.
    pub cursor_us: u64,
    /// Playback speed while playing.
    pub playing: Option<f64>,
    last_frame: Option<Instant>,
    view: Option<(u64, Snapshot)>,
    goto: String,
    note: String,
    message: Option<String>,
    /// The children's answers kept beside the recording, and the questionnaire they answered.
    pub answers: crate::timeline::answers::Answers,
    questionnaire: Questionnaire,
    /// The answers' numbers, computed when the questionnaire is set (never in a frame).
    answer_stats: Vec<crate::stats::questionnaire::ItemStats>,
    /// The session's video at the cursor.
    pub video: super::video::VideoPane,
}

impl SessionReview {
    pub fn new(review: Review) -> Self {
        let path = crate::timeline::answers::Answers::path_for(review.path());
        let (answers, message) = match crate::timeline::answers::Answers::load(&path) {
            Ok(a) => {
                let m = (!a.warnings.is_empty()).then(|| a.warnings.join("\n"));
                (a, m)
            }
            Err(e) => (Default::default(), Some(crate::files::chain(&e))),
        };
        let video = super::video::VideoPane::open(review.path(), &review.recording.events);
        Self {
            video,
            answer_stats: crate::stats::questionnaire::item_stats(
                &Questionnaire::default(),
                &answers.latest(),
            ),
            answers,
            questionnaire: Questionnaire::default(),
            review,
            cursor_us: 0,
            playing: None,
            last_frame: None,
            view: None,
            goto: String::new(),
            note: String::new(),
            message,
        }
    }

    /// The questionnaire the answers are read against (their numbers follow).
    pub fn set_questionnaire(&mut self, questionnaire: Questionnaire) {
        self.answer_stats =
            crate::stats::questionnaire::item_stats(&questionnaire, &self.answers.latest());
        self.questionnaire = questionnaire;
    }

    /// The console's view at the cursor (reconstructed once per cursor position).
    pub fn view(&mut self) -> &Snapshot {
        let stale = self.view.as_ref().is_none_or(|(t, _)| *t != self.cursor_us);
        if stale {
            self.view = Some((self.cursor_us, self.review.view_at(self.cursor_us)));
        }
        let (_, view) = self
            .view
            .get_or_insert_with(|| (self.cursor_us, Snapshot::default()));
        view
    }

    pub fn seek(&mut self, t_us: u64) {
        self.cursor_us = t_us.min(self.review.duration_us());
    }
}

fn mark_colour(m: Mark) -> Color32 {
    match m {
        Mark::Guess => Color32::from_rgb(40, 90, 200),
        Mark::Press => Color32::from_rgb(30, 150, 60),
        Mark::Speech => Color32::from_rgb(150, 150, 150),
        Mark::Motion => Color32::from_rgb(190, 190, 190),
        Mark::Operator => Color32::from_rgb(130, 60, 170),
        Mark::Deviation => Color32::from_rgb(220, 40, 40),
        Mark::Note => Color32::from_rgb(230, 150, 0),
        Mark::Problem => Color32::BLACK,
        Mark::Other => Color32::from_rgb(210, 210, 210),
    }
}

/// The rows of the bar: each mark on its own line, the important ones on top.
fn mark_row(m: Mark) -> usize {
    match m {
        Mark::Problem | Mark::Note => 0,
        Mark::Guess => 1,
        Mark::Press => 2,
        Mark::Operator | Mark::Deviation => 3,
        Mark::Speech | Mark::Motion | Mark::Other => 4,
    }
}

fn secs(t_us: u64) -> String {
    let s = t_us as f64 / 1e6;
    format!("{:02}:{:06.3}", (s / 60.0).floor() as u64, s % 60.0)
}

impl SessionReview {
    pub fn draw(&mut self, ui: &mut egui::Ui) {
        self.playback(ui);
        egui::Panel::top("review-bar").show(ui, |ui| self.bar_panel(ui));
        egui::Panel::left("review-notes")
            .resizable(false)
            .exact_size(330.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.notes_panel(ui));
            });
        if !self.answers.answers.is_empty() {
            egui::Panel::bottom("review-questionnaire")
                .resizable(true)
                .show(ui, |ui| {
                    egui::ScrollArea::vertical().show(ui, |ui| self.questionnaire_panel(ui));
                });
        }
        if self.video.has_video() {
            let mut seek = None;
            egui::Panel::right("review-video")
                .resizable(true)
                .default_size(420.0)
                .show(ui, |ui| {
                    ui.heading("Video");
                    seek = self.video.ui(ui, self.cursor_us);
                });
            if let Some(t) = seek {
                self.playing = None;
                self.seek(t);
            }
        }
        let view = self.view();
        egui::CentralPanel::default().show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| panels::learner_view(ui, view));
        });
    }

    fn playback(&mut self, ui: &mut egui::Ui) {
        let now = Instant::now();
        if let Some(speed) = self.playing {
            if let Some(last) = self.last_frame {
                let dt = now.duration_since(last).as_secs_f64() * speed;
                self.seek(self.cursor_us + (dt * 1e6) as u64);
                if self.cursor_us >= self.review.duration_us() {
                    self.playing = None;
                }
            }
            ui.ctx().request_repaint();
        }
        self.last_frame = Some(now);
    }

    fn bar_panel(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.heading("Review");
            ui.label(self.review.path().display().to_string());
            let meta = &self.review.recording.header.meta;
            if !meta.group_id.is_empty() || !meta.condition.is_empty() {
                ui.label(format!("group {} · {}", meta.group_id, meta.condition));
            }
        });
        for why in &self.review.incomplete {
            ui.colored_label(Color32::from_rgb(200, 90, 0), format!("Incomplete: {why}"));
        }
        if !self.video.has_video()
            && let Some(note) = self.video.note()
        {
            ui.small(note);
        }
        ui.horizontal(|ui| {
            let t = self.cursor_us;
            if ui.button("Previous trial").clicked()
                && let Some(x) = self.review.previous_trial(t)
            {
                self.seek(x);
            }
            if ui.button("Previous press").clicked()
                && let Some(x) = self.review.previous_event(t, Some(Mark::Press))
            {
                self.seek(x);
            }
            if ui.button("Previous event").clicked()
                && let Some(x) = self.review.previous_event(t, None)
            {
                self.seek(x);
            }
            for speed in [1.0, 2.0, 4.0] {
                let on = self.playing == Some(speed);
                if ui.selectable_label(on, format!("Play {speed}x")).clicked() {
                    if self.cursor_us >= self.review.duration_us() {
                        self.cursor_us = 0;
                    }
                    self.playing = Some(speed);
                }
            }
            if ui.button("Pause").clicked() {
                self.playing = None;
            }
            if ui.button("Next event").clicked()
                && let Some(x) = self.review.next_event(t, None)
            {
                self.seek(x);
            }
            if ui.button("Next press").clicked()
                && let Some(x) = self.review.next_event(t, Some(Mark::Press))
            {
                self.seek(x);
            }
            if ui.button("Next trial").clicked()
                && let Some(x) = self.review.next_trial(t)
            {
                self.seek(x);
            }
            ui.separator();
            ui.label(
                RichText::new(format!(
                    "{} of {}",
                    secs(self.cursor_us),
                    secs(self.review.duration_us())
                ))
                .monospace(),
            );
            let label = ui.label("Go to (s)");
            let field = ui
                .add(egui::TextEdit::singleline(&mut self.goto).desired_width(70.0))
                .labelled_by(label.id);
            if field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)) {
                match self.goto.trim().parse::<f64>() {
                    Ok(s) if s >= 0.0 => self.seek((s * 1e6) as u64),
                    _ => self.message = Some(format!("not a time in seconds: {}", self.goto)),
                }
            }
        });
        self.timeline_bar(ui);
        ui.horizontal(|ui| {
            for (m, what) in [
                (Mark::Problem, "problems, notes"),
                (Mark::Guess, "guesses"),
                (Mark::Press, "presses"),
                (Mark::Operator, "operator"),
                (Mark::Deviation, "deviations, warnings"),
                (Mark::Speech, "speech, motion"),
            ] {
                let (r, _) = ui.allocate_exact_size(vec2(10.0, 10.0), Sense::hover());
                ui.painter().rect_filled(r, 1.0, mark_colour(m));
                ui.small(what);
            }
            ui.small("· click or drag the bar to move the cursor");
        });
    }

    fn timeline_bar(&mut self, ui: &mut egui::Ui) {
        let width = ui.available_width();
        let rows = 5.0;
        let row_h = 9.0;
        let (rect, response) =
            ui.allocate_exact_size(vec2(width, rows * row_h + 8.0), Sense::click_and_drag());
        let at = format!("Timeline, at {}", secs(self.cursor_us));
        response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Slider, true, &at));
        let duration = self.review.duration_us().max(1) as f64;
        let x_of = |t: u64| rect.left() + (t as f64 / duration) as f32 * rect.width();
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 2.0, Color32::from_gray(248));
        // one tick per pixel column and row: a long session draws as fast as a short one
        let mut drawn = std::collections::HashSet::new();
        for (i, &t) in self.review.times.iter().enumerate() {
            let m = self.review.marks[i];
            let x = x_of(t);
            if !drawn.insert((x as i32, mark_row(m))) {
                continue;
            }
            let y = rect.top() + 4.0 + mark_row(m) as f32 * row_h;
            painter.line_segment(
                [egui::pos2(x, y), egui::pos2(x, y + row_h - 1.0)],
                Stroke::new(1.0, mark_colour(m)),
            );
        }
        for n in &self.review.notes.notes {
            let x = x_of(n.t_us);
            painter.circle_filled(
                egui::pos2(x, rect.top() + 4.0),
                3.5,
                mark_colour(Mark::Note),
            );
        }
        let cx = x_of(self.cursor_us);
        painter.line_segment(
            [egui::pos2(cx, rect.top()), egui::pos2(cx, rect.bottom())],
            Stroke::new(2.0, Color32::from_rgb(230, 60, 0)),
        );
        let t_at = |x: f32| ((x - rect.left()) / rect.width()).clamp(0.0, 1.0) as f64 * duration;
        if (response.clicked() || response.dragged())
            && let Some(p) = response.interact_pointer_pos()
        {
            self.playing = None;
            self.seek(t_at(p.x) as u64);
        }
        if let Some(p) = response.hover_pos() {
            let t = t_at(p.x) as u64;
            let i = self.review.events_until(t);
            let near = [i.saturating_sub(1), i]
                .into_iter()
                .filter(|&j| j < self.review.times.len())
                .min_by_key(|&j| self.review.times[j].abs_diff(t));
            if let Some(j) = near {
                let e = &self.review.recording.events[j];
                response.on_hover_text(format!("{} {}", secs(e.t_us), describe(&e.kind)));
            }
        }
    }

    fn notes_panel(&mut self, ui: &mut egui::Ui) {
        if let Some(m) = &self.message {
            ui.colored_label(Color32::from_rgb(200, 90, 0), m);
        }
        ui.heading("Review notes");
        ui.small(format!("kept in {}", self.review.notes_path().display()));
        let label = ui.label("Note at the cursor");
        ui.add(egui::TextEdit::singleline(&mut self.note).hint_text("what happened here"))
            .labelled_by(label.id);
        ui.horizontal(|ui| {
            let text = self.note.trim().to_string();
            if ui.button("Add note").clicked() && !text.is_empty() {
                self.save_note(&text, false);
            }
            if ui.button("Add bookmark").clicked() {
                let label = if text.is_empty() {
                    "bookmark".to_string()
                } else {
                    text
                };
                self.save_note(&label, true);
            }
        });
        ui.separator();
        ui.heading("Notes and bookmarks");
        let mut seek = None;
        let recorded = self
            .review
            .recording
            .events
            .iter()
            .filter_map(|e| match &e.kind {
                EventKind::Note { text } => Some((e.t_us, format!("note: {text}"))),
                EventKind::Bookmark { label } => Some((e.t_us, format!("bookmark: {label}"))),
                _ => None,
            });
        let reviewed = self.review.notes.notes.iter().map(|n| {
            let what = if n.bookmark {
                "review bookmark"
            } else {
                "review note"
            };
            (n.t_us, format!("{what}: {}", n.text))
        });
        let mut all: Vec<(u64, String)> = recorded.chain(reviewed).collect();
        all.sort_by_key(|(t, _)| *t);
        for (t, text) in all {
            if ui.link(format!("{} {text}", secs(t))).clicked() {
                seek = Some(t);
            }
        }
        ui.separator();
        ui.heading("Events here");
        let i = self.review.events_until(self.cursor_us);
        for e in &self.review.recording.events[i.saturating_sub(8)..i] {
            ui.small(format!("{} {}", secs(e.t_us), describe(&e.kind)));
        }
        if let Some(t) = seek {
            self.seek(t);
        }
    }

    /// The children's answers before and after playing, and their numbers.
    fn questionnaire_panel(&self, ui: &mut egui::Ui) {
        use crate::questionnaire::Phase;
        ui.heading("Questionnaire");
        let latest = self.answers.latest();
        let mut children: Vec<&str> = Vec::new();
        for a in &latest {
            if !children.contains(&a.child.as_str()) {
                children.push(&a.child);
            }
        }
        egui::Grid::new("review-answers")
            .striped(true)
            .show(ui, |ui| {
                ui.strong("");
                for item in &self.questionnaire.items {
                    for phase in [Phase::Pre, Phase::Post] {
                        if item.asked.includes(phase) {
                            ui.strong(format!(
                                "{} {}",
                                item.key,
                                if phase == Phase::Pre {
                                    "before"
                                } else {
                                    "after"
                                }
                            ));
                        }
                    }
                }
                ui.end_row();
                for c in &children {
                    ui.strong(*c);
                    for item in &self.questionnaire.items {
                        for phase in [Phase::Pre, Phase::Post] {
                            if item.asked.includes(phase) {
                                let a = latest.iter().find(|a| {
                                    a.child == *c && a.item == item.key && a.phase == phase
                                });
                                ui.label(a.map_or("·".to_string(), |a| {
                                    super::super::questionnaire::value_text(item, a.value)
                                }));
                            }
                        }
                    }
                    ui.end_row();
                }
            });
        ui.add_space(6.0);
        super::super::questionnaire::stats_table(
            ui,
            "review-questionnaire-stats",
            &self.answer_stats,
        );
    }

    fn save_note(&mut self, text: &str, bookmark: bool) {
        match self.review.add_note(self.cursor_us, text, bookmark) {
            Ok(()) => {
                self.note.clear();
                self.message = None;
            }
            Err(e) => self.message = Some(format!("the note was not saved: {e:#}")),
        }
    }
}
