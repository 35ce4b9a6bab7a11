//! The session's video beside the review's timeline: the room's recording or a camera's file aligned to the
//! session, the picture at the cursor. A thread of its own holds the file open and decodes; the window asks
//! it for the latest cursor (older asks are dropped) and shows whatever picture has come, so a paint never
//! waits for a frame. Without a video, or with a missing one, a one-line note and the review goes on.

use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use eframe::egui::{self, Color32};

use crate::media::frames::{Frame, FrameReader};
use crate::timeline::media::VideoMap;

/// The width the pictures are decoded at (the height follows the video's shape).
const DECODE_WIDTH: usize = 640;

/// What the decoding thread has to show.
#[derive(Default)]
struct Slot {
    /// The latest picture, taken by the window once.
    frame: Option<Frame>,
    /// Why there is no picture (the file could not be opened or read).
    error: Option<String>,
    period: Option<Duration>,
    duration: Option<Duration>,
    /// A media time the file has no picture at: it ends before (a recording cut off by a kill).
    ends_before: Option<Duration>,
}

/// The video beside a session under review.
pub struct VideoPane {
    map: Option<VideoMap>,
    /// One line said instead of (or about) the picture.
    note: Option<String>,
    ask: Option<mpsc::Sender<Duration>>,
    slot: Arc<Mutex<Slot>>,
    /// The media time last asked for, and whether its picture is still on its way.
    asked: Option<Duration>,
    pending: bool,
    /// What went wrong with the last ask (cleared by the next picture).
    problem: Option<String>,
    texture: Option<egui::TextureHandle>,
    /// The picture shown: its media time, where its frame ends, and its size.
    shown: Option<(Duration, Option<Duration>, [usize; 2])>,
    /// The last picture shown, kept for whoever checks what the window showed.
    pub last_frame: Option<Frame>,
}

impl VideoPane {
    /// The video of the recording at `session` (whose events are `events`), opened on its own thread.
    pub fn open(session: &std::path::Path, events: &[crate::timeline::Event]) -> Self {
        let mut pane = Self {
            map: None,
            note: None,
            ask: None,
            slot: Arc::default(),
            asked: None,
            pending: false,
            problem: None,
            texture: None,
            shown: None,
            last_frame: None,
        };
        match VideoMap::of(session, events) {
            Ok(None) => {
                pane.note = Some(
                    "No video: none was recorded with this session, and none aligned to it \
                     (media align SESSION MEDIA)"
                        .into(),
                );
            }
            Ok(Some(map)) if !map.path.is_file() => {
                pane.note = Some(format!(
                    "The video {} is missing: the review goes on without it",
                    map.path.display()
                ));
            }
            Ok(Some(map)) => {
                pane.ask = spawn(map.path.clone(), pane.slot.clone());
                pane.map = Some(map);
            }
            Err(e) => pane.note = Some(format!("No video: {}", crate::files::chain(&e))),
        }
        pane
    }

    /// Whether a picture asked for has not come yet.
    pub fn waiting(&self) -> bool {
        self.pending
    }

    /// Whether a video is shown (or being opened).
    pub fn has_video(&self) -> bool {
        self.map.is_some()
    }

    /// The note said about the video, or what went wrong showing it, if anything.
    pub fn note(&self) -> Option<&str> {
        self.problem.as_deref().or(self.note.as_deref())
    }

    /// The cursor's media time; `None` before the media started.
    fn media_at(&self, cursor_us: u64) -> Option<Duration> {
        let map = self.map.as_ref()?;
        let t = map.media_at(cursor_us)?;
        let slot = self.slot.lock().ok()?;
        // past the end: its last picture
        Some(match (slot.duration, slot.period) {
            (Some(d), p) if t >= d => d.saturating_sub(p.unwrap_or(Duration::from_millis(40))),
            _ => t,
        })
    }

    /// Asks for the picture at the cursor and takes the one that came (never waits).
    fn follow(&mut self, ctx: &egui::Context, cursor_us: u64) {
        let want = self.media_at(cursor_us);
        if want.is_some() && want != self.asked {
            if let (Some(ask), Some(t)) = (&self.ask, want) {
                self.pending = ask.send(t).is_ok();
            }
            self.asked = want;
        }
        let (frame, error) = match self.slot.lock() {
            Ok(mut s) => (s.frame.take(), s.error.take()),
            Err(_) => (None, Some("the video's reader stopped".into())),
        };
        if let Some(e) = error {
            self.problem = Some(format!("The video cannot be shown: {e}"));
            self.pending = false;
        }
        if let Some(f) = frame {
            self.problem = None;
            self.pending = false;
            let image = egui::ColorImage::from_rgb([f.width, f.height], &f.rgb);
            match &mut self.texture {
                Some(t) => t.set(image, egui::TextureOptions::LINEAR),
                None => {
                    self.texture =
                        Some(ctx.load_texture("review-video", image, egui::TextureOptions::LINEAR));
                }
            }
            self.shown = Some((f.pts, f.end, [f.width, f.height]));
            self.last_frame = Some(f);
        }
    }

    /// The session time one frame after (`step` 1) or before (-1) the picture shown.
    fn stepped(&self, step: i32) -> Option<u64> {
        let map = self.map.as_ref()?;
        let (_, end, _) = self.shown?;
        let end = end?;
        let period = self.slot.lock().ok()?.period?;
        // into the middle of the next frame, or of the one before the frame shown: a frame's time stamps
        // wander by a few milliseconds, never by half a frame
        let t = if step > 0 {
            end + period / 2
        } else {
            end.checked_sub(period + period / 2)?
        };
        map.session_at(t)
    }

    /// Draws the picture at `cursor_us`; returns a new cursor when the researcher stepped a frame.
    pub fn ui(&mut self, ui: &mut egui::Ui, cursor_us: u64) -> Option<u64> {
        self.follow(ui.ctx(), cursor_us);
        if let Some(note) = &self.note {
            ui.colored_label(Color32::from_rgb(120, 120, 120), note);
        }
        if let Some(p) = &self.problem {
            ui.colored_label(Color32::from_rgb(200, 90, 0), p);
        }
        let map = self.map.as_ref()?;
        let mut seek = None;
        ui.horizontal(|ui| {
            if ui.button("Previous frame").clicked() {
                seek = self.stepped(-1);
            }
            if ui.button("Next frame").clicked() {
                seek = self.stepped(1);
            }
            let from = map
                .path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            ui.small(format!("{from} ({})", map.method));
        });
        let ends_before = self.slot.lock().ok().and_then(|s| s.ends_before);
        match (self.media_at(cursor_us), &self.texture, self.shown) {
            (None, _, _) => {
                ui.label("Video: not started yet at the cursor");
            }
            (Some(t), _, _) if ends_before.is_some_and(|e| t >= e) => {
                // a file cut off (a kill): no stale picture, and where it ends
                self.pending = false;
                ui.label(format!(
                    "Video: it ends before here (it has no picture at {:.1} s of the video)",
                    t.as_secs_f64()
                ));
            }
            (Some(_), Some(t), Some((pts, _, [w, h]))) => {
                let width = ui.available_width().min(w as f32);
                let size = egui::vec2(width, width * h as f32 / w.max(1) as f32);
                ui.add(egui::Image::new((t.id(), size)));
                ui.label(format!("Video at {:.3} s", pts.as_secs_f64()));
            }
            (Some(_), _, _) => {
                ui.label("Video: opening");
            }
        }
        if self.pending {
            // a picture is on its way: look again soon
            ui.ctx().request_repaint_after(Duration::from_millis(30));
        }
        seek
    }
}

/// The decoding thread: opens `path`, then answers the latest ask until the window lets go.
fn spawn(path: std::path::PathBuf, slot: Arc<Mutex<Slot>>) -> Option<mpsc::Sender<Duration>> {
    let (tx, rx) = mpsc::channel::<Duration>();
    let put = move |f: &mut dyn FnMut(&mut Slot)| {
        if let Ok(mut s) = slot.lock() {
            f(&mut s);
        }
    };
    std::thread::Builder::new()
        .name("review-video".into())
        .spawn(move || {
            let reader = match FrameReader::open_width(&path, DECODE_WIDTH) {
                Ok(r) => r,
                Err(e) => {
                    let message = crate::files::chain(&e);
                    put(&mut |s| s.error = Some(message.clone()));
                    return;
                }
            };
            let (period, duration) = (reader.period(), reader.duration());
            put(&mut |s| {
                s.period = period;
                s.duration = duration;
            });
            while let Ok(mut t) = rx.recv() {
                // only the latest cursor matters
                while let Ok(later) = rx.try_recv() {
                    t = later;
                }
                match reader.frame_at(t) {
                    Ok(f) => {
                        let mut f = Some(f);
                        put(&mut |s| {
                            s.frame = f.take();
                            if s.ends_before.is_some_and(|e| e <= t) {
                                s.ends_before = None;
                            }
                        });
                    }
                    Err(crate::media::MediaError::NoPicture(_)) => {
                        put(&mut |s| {
                            s.ends_before = Some(s.ends_before.map_or(t, |e| e.min(t)));
                        });
                    }
                    Err(e) => {
                        let message = crate::files::chain(&e);
                        put(&mut |s| s.error = Some(message.clone()));
                    }
                }
            }
        })
        .ok()
        .map(|_| tx)
}
