//! A folder of sessions under review: the paper's numbers by condition, the figures, the report, and the
//! sessions to open.

use super::*;

/// A folder of sessions: the analysis, and the sessions to open.
pub struct FolderReview {
    pub dir: PathBuf,
    pub analysis: Analysis,
    pub(super) message: Option<String>,
    /// Fig. 5's analysis of variance and the questionnaires' tables (heading, numbers), computed once when
    /// the folder opens, never in a frame.
    anova: Option<crate::review::analysis::EntropyAnova>,
    questionnaires: Vec<(String, Vec<crate::stats::questionnaire::ItemStats>)>,
}

fn name_of(g: &crate::review::analysis::Group) -> &str {
    if g.condition.is_empty() {
        "(none)"
    } else {
        &g.condition
    }
}

impl FolderReview {
    pub fn new(dir: PathBuf, analysis: Analysis, message: Option<String>) -> Self {
        let anova = analysis.entropy_anova(crate::review::analysis::ANOVA_MIN_PROBLEMS);
        let mut questionnaires = Vec::new();
        if let Some(all) = analysis.questionnaire_stats(None) {
            questionnaires.push(("Questionnaires (all sessions)".to_string(), all));
            if analysis.groups.len() > 1 {
                for g in &analysis.groups {
                    if let Some(items) = analysis.questionnaire_stats(Some(&g.condition)) {
                        questionnaires.push((format!("Questionnaires: {}", name_of(g)), items));
                    }
                }
            }
        }
        Self {
            dir,
            analysis,
            message,
            anova,
            questionnaires,
        }
    }

    /// Draws the analysis; returns a session the researcher chose to open.
    pub fn draw(&mut self, ui: &mut egui::Ui) -> Option<PathBuf> {
        let mut open = None;
        egui::Panel::left("folder-sessions")
            .resizable(false)
            .exact_size(330.0)
            .show(ui, |ui| {
                ui.heading("Sessions");
                ui.label(self.dir.display().to_string());
                if ui.button("Write report").clicked() {
                    // a report written before is kept: the next goes to report-2, report-3, ...
                    let out = (1..1000)
                        .map(|k| match k {
                            1 => self.dir.join("report"),
                            k => self.dir.join(format!("report-{k}")),
                        })
                        .find(|p| !p.exists())
                        .unwrap_or_else(|| self.dir.join("report"));
                    self.message = Some(match write_report(&self.analysis, &out, false) {
                        Ok(w) if w.warnings.is_empty() => {
                            format!("wrote {} files to {}", w.files.len(), out.display())
                        }
                        Ok(w) => format!(
                            "wrote {} files to {}; {}",
                            w.files.len(),
                            out.display(),
                            w.warnings.join("; ")
                        ),
                        Err(e) => format!("the report was not written: {e:#}"),
                    });
                }
                if let Some(m) = &self.message {
                    ui.label(m);
                }
                ui.separator();
                egui::ScrollArea::vertical().show(ui, |ui| {
                    for r in &self.analysis.recordings {
                        let name = r
                            .path
                            .file_name()
                            .map(|n| n.to_string_lossy().into_owned())
                            .unwrap_or_default();
                        let mut text = format!("{name} ({})", r.header.meta.condition);
                        if !r.is_complete() {
                            text.push_str(" incomplete");
                        }
                        if ui.link(text).clicked() {
                            open = Some(r.path.clone());
                        }
                    }
                });
            });
        egui::CentralPanel::default().show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.numbers_ui(ui));
        });
        open
    }

    fn numbers_ui(&self, ui: &mut egui::Ui) {
        let a = &self.analysis;
        ui.heading(format!("{} sessions", a.recordings.len()));
        egui::Grid::new("group-numbers")
            .striped(true)
            .show(ui, |ui| {
                ui.strong("");
                for g in &a.groups {
                    ui.strong(if g.condition.is_empty() {
                        "(none)"
                    } else {
                        &g.condition
                    });
                }
                ui.end_row();
                let reports: Vec<_> = a.groups.iter().map(|g| (g, &g.report)).collect();
                let row =
                    |ui: &mut egui::Ui,
                     name: &str,
                     f: &dyn Fn(&crate::stats::StatsReport) -> String| {
                        ui.label(name);
                        for (_, r) in &reports {
                            ui.label(f(r));
                        }
                        ui.end_row();
                    };
                let opt = |x: Option<f64>| x.map_or_else(|| "-".into(), |v| format!("{v:.2}"));
                ui.label("sessions");
                for g in &a.groups {
                    ui.label(g.sessions.to_string());
                }
                ui.end_row();
                row(ui, "problems", &|r| r.problems.to_string());
                row(ui, "trials per problem", &|r| {
                    let t = &r.trials_per_problem;
                    format!(
                        "{} ± {} (min {}, max {})",
                        opt(t.mean),
                        opt(t.sd),
                        t.min,
                        t.max
                    )
                });
                row(ui, "perseverative errors", &|r| {
                    r.perseverative_errors.to_string()
                });
                row(ui, "win-shifts", &|r| r.win_shifts.to_string());
                row(ui, "lucky first guesses", &|r| {
                    r.lucky_first_guesses.to_string()
                });
                row(ui, "incorrect feedback", &|r| {
                    format!(
                        "{} green, {} red",
                        r.incorrect_feedback.false_positives, r.incorrect_feedback.false_negatives
                    )
                });
                row(ui, "final entropy (bits)", &|r| {
                    format!(
                        "{} ± {}",
                        opt(r.final_entropy.mean),
                        opt(r.final_entropy.sd)
                    )
                });
                row(ui, "final Q entropy (bits)", &|r| {
                    format!(
                        "{} ± {}",
                        opt(r.final_q_entropy.mean),
                        opt(r.final_q_entropy.sd)
                    )
                });
            });
        self.tests_ui(ui);
        self.figures_ui(ui);
    }

    /// The two groups compared, the ANOVA of entropy, and the questionnaires' numbers.
    fn tests_ui(&self, ui: &mut egui::Ui) {
        let a = &self.analysis;
        if let Some(c) = &a.comparison {
            ui.add_space(6.0);
            ui.strong("Wilcoxon-Mann-Whitney between the two groups");
            for (k, t) in c.measures() {
                ui.label(format!("{k}: {}", t.describe()));
            }
        }
        if let Some(anova) = &self.anova {
            ui.add_space(6.0);
            ui.strong(anova.title());
            for (name, line) in anova.effects() {
                ui.label(format!("{name}: {line}"));
            }
        }
        if !self.questionnaires.is_empty() {
            ui.separator();
        }
        for (k, (heading, items)) in self.questionnaires.iter().enumerate() {
            ui.add_space(4.0);
            ui.strong(heading);
            crate::ui::questionnaire::stats_table(ui, &format!("folder-questionnaire-{k}"), items);
        }
    }

    /// The paper's figures 5 and 6 and the histogram of trials per problem.
    fn figures_ui(&self, ui: &mut egui::Ui) {
        let a = &self.analysis;
        ui.separator();
        ui.strong("Entropy by trial number (mean over problems; the paper's Fig. 5)");
        Plot::new("fig5")
            .height(220.0)
            .legend(Legend::default())
            .x_axis_label("trial")
            .y_axis_label("bits")
            .show(ui, |plot| {
                for g in &a.groups {
                    let pts: Vec<[f64; 2]> = g
                        .summary
                        .entropy_by_trial
                        .iter()
                        .enumerate()
                        .filter(|(_, r)| r.count() > 0)
                        .map(|(k, r)| [(k + 1) as f64, r.mean()])
                        .collect();
                    plot.line(Line::new(g.condition.clone(), PlotPoints::from(pts)));
                }
            });
        ui.strong("Trials per problem");
        Plot::new("histogram")
            .height(180.0)
            .legend(Legend::default())
            .show(ui, |plot| {
                let n = a.groups.len().max(1) as f64;
                for (i, g) in a.groups.iter().enumerate() {
                    let bars: Vec<Bar> = g
                        .summary
                        .tpp_histogram
                        .iter()
                        .enumerate()
                        .filter(|(_, c)| **c > 0)
                        .map(|(k, c)| {
                            Bar::new(k as f64 + (i as f64 - (n - 1.0) / 2.0) * 0.8 / n, *c as f64)
                                .width(0.8 / n)
                        })
                        .collect();
                    plot.bar_chart(BarChart::new(g.condition.clone(), bars));
                }
            });
        ui.strong("Final Q values by correct toy (the paper's Fig. 6)");
        ui.horizontal_wrapped(|ui| {
            for g in &a.groups {
                ui.vertical(|ui| {
                    ui.label(&g.condition);
                    egui::Grid::new(format!("fig6-{}", g.condition)).show(ui, |ui| {
                        ui.label("");
                        for t in &a.toys {
                            ui.small(t);
                        }
                        ui.end_row();
                        for (r, row) in g.final_q.mean.iter().enumerate() {
                            ui.small(&a.toys[r]);
                            for v in row {
                                ui.small(v.map(|q| format!("{q:+.2}")).unwrap_or_default());
                            }
                            ui.end_row();
                        }
                    });
                });
            }
        });
    }
}
