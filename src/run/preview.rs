//! A gesture previewed on the simulated Kaspar of the same body, before it is played on the robot: a
//! simulator on pseudo-terminals and a robot driving it through the real drivers and the one gate, on a
//! thread of its own, sampling the joints it moves as they go (the panel draws their curves). The console's
//! stop reaches it as it reaches the robot: its own latch, engaged before its servos get the stop.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use parking_lot::Mutex;

use crate::robot::body::BodyConfig;
use crate::robot::sim::{SimKaspar, SimLog};
use crate::robot::{Robot, RobotBody, StopHandle, serial_opener};
use crate::session::{Body, BodyEditor};
use crate::stop::{StopCause, StopLatch};

/// How often the preview reads the joints back.
const SAMPLE: Duration = Duration::from_millis(40);
/// How long the preview goes on after its last keyframe's motion and hold, so the curves end at rest.
const TAIL: Duration = Duration::from_millis(300);
/// The longest a preview runs.
const LONGEST: Duration = Duration::from_mins(2);

/// What a preview has shown so far.
#[derive(Debug, Clone, Default)]
pub struct PreviewState {
    pub gesture: String,
    /// Each moved joint's present position as read from the simulated servos: (seconds, degrees).
    pub samples: BTreeMap<String, Vec<[f64; 2]>>,
    pub done: bool,
    /// The stop ended it.
    pub stopped: bool,
    pub error: Option<String>,
    /// Everything the simulated servos were told, once it is done.
    pub log: Option<SimLog>,
    /// The warnings of the robot (a keyframe slowed down to a limit, a target clamped).
    pub warnings: Vec<String>,
}

/// A running (or finished) preview.
pub struct Preview {
    state: Arc<Mutex<PreviewState>>,
    stop: Arc<Mutex<Option<StopHandle>>>,
    latch: Arc<StopLatch>,
    thread: Option<JoinHandle<()>>,
}

impl Preview {
    /// Starts previewing `gesture` of `body` (with the panel's poses and gestures in it) on a new simulated
    /// Kaspar whose joints stand as `stand` says (where the robot is; the others at rest); `repaint` is
    /// called when there is something new to draw.
    pub fn start(
        body: BodyConfig,
        gesture: &str,
        stand: Vec<(String, f64)>,
        repaint: Box<dyn Fn() + Send>,
    ) -> std::io::Result<Self> {
        let state = Arc::new(Mutex::new(PreviewState {
            gesture: gesture.to_string(),
            ..PreviewState::default()
        }));
        let stop = Arc::new(Mutex::new(None));
        let latch = Arc::new(StopLatch::new());
        let (st, sp, la, name) = (
            state.clone(),
            stop.clone(),
            latch.clone(),
            gesture.to_string(),
        );
        let thread = std::thread::Builder::new()
            .name("preview".into())
            .spawn(move || {
                let result = run(&body, &name, &stand, &st, &sp, &la, &*repaint);
                let mut s = st.lock();
                if let Err(e) = result {
                    s.error = Some(e);
                }
                s.done = true;
                drop(s);
                repaint();
            })?;
        Ok(Self {
            state,
            stop,
            latch,
            thread: Some(thread),
        })
    }

    pub fn state(&self) -> PreviewState {
        self.state.lock().clone()
    }

    pub fn is_running(&self) -> bool {
        !self.state.lock().done
    }

    /// The stop: the latch first (nothing passes the gate after it), then the stop behaviour to the servos.
    pub fn stop(&self, by: &str) {
        self.latch.engage(StopCause::Operator(by.to_string()));
        if let Some(h) = self.stop.lock().as_ref()
            && let Err(e) = h.stop(StopCause::Operator(by.to_string()))
        {
            tracing::warn!("stopping the preview: {e}");
        }
        let mut s = self.state.lock();
        if !s.done {
            s.stopped = true;
        }
    }
}

impl Drop for Preview {
    fn drop(&mut self) {
        self.stop("the preview was closed");
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn run(
    body: &BodyConfig,
    gesture: &str,
    stand: &[(String, f64)],
    state: &Mutex<PreviewState>,
    stop: &Mutex<Option<StopHandle>>,
    latch: &Arc<StopLatch>,
    repaint: &dyn Fn(),
) -> Result<(), String> {
    let sim = SimKaspar::start_standing(body, None, stand)
        .map_err(|e| format!("the simulated Kaspar: {e}"))?;
    let robot = Robot::connect_gated(sim.body_on_ports(), serial_opener(), latch.clone());
    *stop.lock() = Some(robot.stop_handle());
    let mut rb = RobotBody::new(robot);
    let result = play(&mut rb, gesture, stand, state, latch, repaint);
    state.lock().warnings.extend(rb.take_warnings());
    drop(rb);
    state.lock().log = Some(sim.shutdown_with_log());
    result
}

/// Plays the gesture on the simulator as a session would (its first keyframe now, each later one after the
/// previous move and hold), reading the moved joints back between keyframes.
fn play(
    rb: &mut RobotBody,
    gesture: &str,
    stand: &[(String, f64)],
    state: &Mutex<PreviewState>,
    latch: &StopLatch,
    repaint: &dyn Fn(),
) -> Result<(), String> {
    let (joints, total) = {
        let b = rb.config();
        let steps = b.gestures.get(gesture).cloned().unwrap_or_default();
        let moved: std::collections::BTreeSet<&String> = steps
            .iter()
            .filter_map(|s| b.poses.get(&s.pose))
            .flat_map(|p| p.keys())
            .collect();
        let joints: Vec<(usize, String)> = moved
            .into_iter()
            .filter_map(|n| b.joint_index(n).map(|j| (j, n.clone())))
            .collect();
        let from: Vec<f64> = b
            .joints
            .iter()
            .map(|j| {
                stand
                    .iter()
                    .find(|(n, _)| *n == j.name)
                    .map_or(j.rest_deg, |s| s.1)
            })
            .collect();
        let plan = crate::robot::body::keyframes::plan(b, &b.poses, &steps, &from);
        (joints, crate::bounds::seconds(plan.total_s))
    };
    rb.wake().map_err(|e| e.to_string())?;
    let t0 = Instant::now();
    let mut later = rb.gesture(gesture).map_err(|e| e.to_string())?;
    later.reverse();
    loop {
        if !latch.is_open() {
            return Ok(());
        }
        let now = t0.elapsed();
        if let Some((at, _)) = later.last()
            && now >= *at
            && let Some((_, step)) = later.pop()
            && let Err(e) = rb.pose_in(&step.pose, step.move_s)
        {
            if e.is_refused() && !latch.is_open() {
                return Ok(());
            }
            return Err(e.to_string());
        }
        sample(rb, &joints, now, state);
        repaint();
        if later.is_empty() && now > total + TAIL || now > LONGEST {
            return Ok(());
        }
        std::thread::sleep(SAMPLE);
    }
}

fn sample(
    rb: &mut RobotBody,
    joints: &[(usize, String)],
    now: Duration,
    state: &Mutex<PreviewState>,
) {
    let Ok(present) = rb.read_joints() else {
        return;
    };
    let mut s = state.lock();
    for (j, name) in joints {
        if let Some(Some(deg)) = present.get(*j) {
            s.samples
                .entry(name.clone())
                .or_default()
                .push([now.as_secs_f64(), *deg]);
        }
    }
}
