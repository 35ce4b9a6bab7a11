//! The paper's figures as SVG, written by hand: a few lines, rectangles and labels need no plotting library,
//! and the files open in any browser or vector editor for a paper.

use std::fmt::Write;

use super::analysis::{Analysis, Group};
use crate::svg::{Svg, esc};

const W: f64 = 720.0;
const H: f64 = 420.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 160.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 60.0;
/// Colours of the groups, in order.
const COLOURS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
];
/// The same colours mixed with white, for the spread bands (solid, so that every renderer shows them alike).
const LIGHT: [&str; 6] = [
    "#c7ddee", "#f5c9c9", "#cae8ca", "#e4d9ef", "#ffdfc2", "#e2d4d1",
];

fn name(g: &Group) -> String {
    if g.condition.is_empty() {
        "(no condition)".into()
    } else {
        g.condition.clone()
    }
}

/// The figures' own parts: axes with ticks and the legend.
trait Figure {
    fn axes(&mut self, xmax: usize, ymax: f64, ystep: f64, xlabel: &str, ylabel: &str);
    fn legend(&mut self, i: usize, label: &str);
}

impl Figure for Svg {
    /// Axes with ticks: x from 1 to `xmax` (integers), y from 0 to `ymax` every `ystep`.
    fn axes(&mut self, xmax: usize, ymax: f64, ystep: f64, xlabel: &str, ylabel: &str) {
        let (x0, y0, x1, y1) = (LEFT, H - BOTTOM, W - RIGHT, TOP);
        self.line(x0, y0, x1, y0, "black");
        self.line(x0, y0, x0, y1, "black");
        let step = (xmax / 15).max(1);
        for k in (1..=xmax).filter(|k| (k - 1) % step == 0) {
            let x = xpos(k as f64, xmax);
            self.line(x, y0, x, y0 + 4.0, "black");
            self.text(x, y0 + 18.0, "middle", &k.to_string());
        }
        let ticks = (ymax / ystep + 1e-9).floor() as usize;
        for i in 0..=ticks {
            let v = ystep * i as f64;
            let y = ypos(v, ymax);
            self.line(x0 - 4.0, y, x0, y, "black");
            self.line(x0, y, x1, y, "#e0e0e0");
            let label = if ystep.fract() == 0.0 {
                format!("{v:.0}")
            } else {
                format!("{v:.1}")
            };
            self.text(x0 - 8.0, y + 4.0, "end", &label);
        }
        self.text(f64::midpoint(x0, x1), H - 18.0, "middle", xlabel);
        let _ = writeln!(
            self.out,
            r#"<text transform="translate(18 {:.1}) rotate(-90)" text-anchor="middle">{}</text>"#,
            f64::midpoint(y0, y1),
            esc(ylabel)
        );
    }

    fn legend(&mut self, i: usize, label: &str) {
        let y = TOP + 10.0 + 20.0 * i as f64;
        self.rect(
            W - RIGHT + 20.0,
            y - 9.0,
            14.0,
            10.0,
            COLOURS[i % COLOURS.len()],
            "",
        );
        self.text(W - RIGHT + 40.0, y, "start", label);
    }
}

fn xpos(k: f64, xmax: usize) -> f64 {
    let span = (xmax.max(2) - 1) as f64;
    LEFT + 10.0 + (k - 1.0) / span * (W - RIGHT - LEFT - 20.0)
}

fn ypos(v: f64, ymax: f64) -> f64 {
    H - BOTTOM - v / ymax.max(1e-9) * (H - BOTTOM - TOP)
}

/// Fig. 5: the entropy before each trial by trial number, mean over problems and one standard deviation
/// either side, one line per group.
pub fn entropy_by_trial(a: &Analysis) -> String {
    entropy_lines(
        &a.groups,
        a.toys.len(),
        "Entropy by trial number (mean ± sd over problems)",
    )
}

/// Fig. 5 of `groups` (conditions, or a study's arms) over `toys` toys, under `title`.
pub fn entropy_lines(groups: &[Group], toys: usize, title: &str) -> String {
    let mut svg = Svg::new(W, H, title);
    let ymax = (toys.max(2) as f64).log2();
    let xmax = groups
        .iter()
        .map(|g| g.summary.entropy_by_trial.len())
        .max()
        .unwrap_or(1)
        .max(2);
    svg.axes(
        xmax,
        ymax,
        0.5,
        "trial number within the problem",
        "entropy (bits)",
    );
    let rows_of = |g: &Group| -> Vec<(f64, f64, f64)> {
        g.summary
            .entropy_by_trial
            .iter()
            .enumerate()
            .filter(|(_, r)| r.count() > 0)
            .map(|(k, r)| {
                let sd = if r.count() > 1 { r.sd() } else { 0.0 };
                ((k + 1) as f64, r.mean(), sd)
            })
            .collect()
    };
    // the spreads first, then every mean line over them
    for (i, g) in groups.iter().enumerate() {
        let rows = rows_of(g);
        let mut band: Vec<String> = rows
            .iter()
            .map(|(k, m, sd)| {
                format!(
                    "{:.1},{:.1}",
                    xpos(*k, xmax),
                    ypos((m + sd).min(ymax), ymax)
                )
            })
            .collect();
        band.extend(rows.iter().rev().map(|(k, m, sd)| {
            format!("{:.1},{:.1}", xpos(*k, xmax), ypos((m - sd).max(0.0), ymax))
        }));
        if !band.is_empty() {
            let _ = writeln!(
                svg.out,
                r#"<polygon class="spread" points="{}" fill="{}" fill-opacity="0.6" stroke="none"/>"#,
                band.join(" "),
                LIGHT[i % LIGHT.len()]
            );
        }
    }
    for (i, g) in groups.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let rows = rows_of(g);
        if rows.is_empty() {
            continue;
        }
        let line: Vec<String> = rows
            .iter()
            .map(|(k, m, _)| format!("{:.1},{:.1}", xpos(*k, xmax), ypos(*m, ymax)))
            .collect();
        // a path rather than a polyline: some renderers close a polyline into a polygon
        let _ = writeln!(
            svg.out,
            r#"<path class="mean" data-group="{}" d="M {}" fill="none" stroke="{colour}" stroke-width="2.5"/>"#,
            esc(&g.condition),
            line.join(" L ")
        );
        for (k, m, _) in &rows {
            let _ = writeln!(
                svg.out,
                r#"<circle cx="{:.1}" cy="{:.1}" r="3.5" fill="{colour}" stroke="{colour}"/>"#,
                xpos(*k, xmax),
                ypos(*m, ymax)
            );
        }
        svg.legend(i, &format!("{} ({} problems)", name(g), g.summary.problems));
    }
    svg.finish()
}

/// The histogram of trials per problem, the groups side by side.
pub fn trials_per_problem(a: &Analysis) -> String {
    let mut svg = Svg::new(W, H, "Trials per problem");
    let hist: Vec<&Vec<u64>> = a.groups.iter().map(|g| &g.summary.tpp_histogram).collect();
    let xmax = hist
        .iter()
        .map(|h| h.len().saturating_sub(1))
        .max()
        .unwrap_or(1)
        .max(2);
    let ymax = hist
        .iter()
        .flat_map(|h| h.iter())
        .copied()
        .max()
        .unwrap_or(1)
        .max(1) as f64;
    let step = (ymax / 5.0).ceil().max(1.0);
    svg.axes(xmax, ymax, step, "trials", "problems");
    let slot = (xpos(2.0, xmax) - xpos(1.0, xmax)) * 0.8;
    let width = slot / a.groups.len().max(1) as f64;
    for (i, g) in a.groups.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        for (k, &count) in g.summary.tpp_histogram.iter().enumerate().skip(1) {
            if count == 0 {
                continue;
            }
            let x = xpos(k as f64, xmax) - slot / 2.0 + width * i as f64;
            let y = ypos(count as f64, ymax);
            svg.rect(
                x,
                y,
                width,
                H - BOTTOM - y,
                colour,
                &format!(
                    r#"class="bar" data-group="{}" data-trials="{k}" data-problems="{count}""#,
                    esc(&g.condition)
                ),
            );
        }
        svg.legend(i, &name(g));
    }
    svg.finish()
}

/// Fig. 6: the mean final Q values at a location by its correct toy, one matrix per group.
pub fn final_q(a: &Analysis) -> String {
    let n = a.toys.len().max(1);
    let cell = 58.0;
    let matrix_w = 110.0 + cell * n as f64;
    let w = 40.0 + matrix_w * a.groups.len().max(1) as f64;
    let h = 150.0 + cell * n as f64;
    let mut svg = Svg::new(
        w,
        h,
        "Final Q values by correct toy (rows: correct toy; columns: toy)",
    );
    for (gi, g) in a.groups.iter().enumerate() {
        let x0 = 40.0 + matrix_w * gi as f64 + 80.0;
        let y0 = 90.0;
        svg.text(x0 + cell * n as f64 / 2.0, 56.0, "middle", &name(g));
        for (j, toy) in a.toys.iter().enumerate() {
            svg.text(x0 + cell * j as f64 + cell / 2.0, y0 - 8.0, "middle", toy);
            svg.text(
                x0 - 6.0,
                y0 + cell * j as f64 + cell / 2.0 + 4.0,
                "end",
                toy,
            );
        }
        for (r, row) in g.final_q.mean.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                let (x, y) = (x0 + cell * c as f64, y0 + cell * r as f64);
                let (fill, label) = match v {
                    Some(q) => (heat(*q), format!("{q:+.2}")),
                    None => ("#f4f4f4".to_string(), String::new()),
                };
                svg.rect(
                    x,
                    y,
                    cell,
                    cell,
                    &fill,
                    &format!(r##"stroke="#999" class="cell" data-group="{}" data-row="{r}" data-col="{c}""##, esc(&g.condition)),
                );
                if !label.is_empty() {
                    svg.text(x + cell / 2.0, y + cell / 2.0 + 4.0, "middle", &label);
                }
            }
        }
    }
    svg.finish()
}

/// Green for positive values, red for negative, white at zero (saturating at ±1).
fn heat(q: f64) -> String {
    let t = q.clamp(-1.0, 1.0);
    let (r, g, b) = if t >= 0.0 {
        (255.0 * (1.0 - t), 255.0 - 95.0 * t, 255.0 * (1.0 - t))
    } else {
        (255.0 + 0.0 * t, 255.0 * (1.0 + t), 255.0 * (1.0 + t))
    };
    format!("#{:02x}{:02x}{:02x}", r as u8, g as u8, b as u8)
}

/// The answers' colours: a Likert item's five values from the unhappiest face to the happiest, a choice's
/// options in the groups' colours.
const LIKERT: [&str; 5] = ["#f07869", "#f7af73", "#f8dc6e", "#bede78", "#7dcd7d"];
const MISSING: &str = "#c8c8c8";

/// The questionnaires (section 6.3): per item a bar before and a bar after playing, each the distribution of
/// the children's answers stacked from the lowest value up, with those who did not answer in grey on top;
/// heights are shares of the children asked. `None` when no session has answers.
pub fn questionnaire(a: &Analysis) -> Option<String> {
    let items = a.questionnaire_stats(None)?;
    let bar = 46.0;
    let pair = 2.0 * bar + 50.0;
    let w = (LEFT + 40.0 + pair * items.len() as f64 + 40.0).max(480.0);
    let (h, top, bottom) = (440.0, 50.0, 110.0);
    let mut svg = Svg::new(
        w,
        h,
        "Questionnaires: answers before and after playing (share of the children asked)",
    );
    let y = |share: f64| h - bottom - share * (h - bottom - top);
    for i in 0..=4 {
        let share = i as f64 / 4.0;
        svg.line(LEFT - 4.0, y(share), w - 30.0, y(share), "#e0e0e0");
        svg.text(LEFT - 8.0, y(share) + 4.0, "end", &format!("{}%", i * 25));
    }
    svg.line(LEFT, y(0.0), w - 30.0, y(0.0), "black");
    for (k, item) in items.iter().enumerate() {
        let def = a.questionnaire.item(&item.item);
        let x0 = LEFT + 30.0 + pair * k as f64;
        for (j, p) in item.phases.iter().enumerate() {
            let x = x0 + j as f64 * (bar + 10.0);
            let asked = (p.n + p.missing).max(1) as f64;
            let mut base = 0.0;
            let segments = p
                .counts
                .iter()
                .enumerate()
                .map(|(v, c)| (v, *c as f64))
                .chain(std::iter::once((usize::MAX, p.missing as f64)));
            for (v, count) in segments {
                if count == 0.0 {
                    continue;
                }
                let share = count / asked;
                let (fill, name) = match (v, def.map(|d| &d.kind)) {
                    (usize::MAX, _) => (MISSING, "none".to_string()),
                    (v, Some(crate::questionnaire::Kind::Choice { options })) => (
                        COLOURS[v % COLOURS.len()],
                        options.get(v).cloned().unwrap_or_default(),
                    ),
                    (v, _) => (LIKERT[v.min(4)], (v + 1).to_string()),
                };
                let (top_y, bottom_y) = (y(base + share), y(base));
                svg.rect(x, top_y, bar, bottom_y - top_y, fill, r#"stroke="white""#);
                if bottom_y - top_y >= 14.0 {
                    svg.text(
                        x + bar / 2.0,
                        f64::midpoint(top_y, bottom_y) + 4.0,
                        "middle",
                        &name,
                    );
                }
                base += share;
            }
            let phase = match p.phase {
                crate::questionnaire::Phase::Pre => "before",
                crate::questionnaire::Phase::Post => "after",
            };
            svg.text(x + bar / 2.0, y(0.0) + 16.0, "middle", phase);
            svg.text(
                x + bar / 2.0,
                y(0.0) + 30.0,
                "middle",
                &format!("n = {}", p.n),
            );
        }
        svg.text(x0 + bar + 5.0, y(0.0) + 50.0, "middle", &item.item);
        let test = if let Some(s) = &item.signed_rank {
            format!("signed-rank p = {:.3}", s.p)
        } else if let Some(m) = &item.mcnemar {
            format!("McNemar p = {:.3}", m.p)
        } else {
            String::new()
        };
        svg.text(x0 + bar + 5.0, y(0.0) + 66.0, "middle", &test);
    }
    svg.text(
        LEFT,
        h - 14.0,
        "start",
        "1-5: the faces from the lowest anchor to the highest; grey: no answer",
    );
    Some(svg.finish())
}
