//! The Body panel's live readback, off the session's thread: the panel asks a few times a second where every
//! joint is, and a bus of 22 servos (more when one does not answer and each read waits out the port's
//! timeout) takes long enough that a child's press would wait behind it. The session only says that the
//! panel wants the positions; a thread of its own reads them, each under its own short hold of its bus's lock
//! (as the stop path takes it, the stop never waits for more than one packet), and the panel reads what it
//! found. Reading moves nothing, so it needs no gate; a bus found lost is the session's health check's to
//! report, not this thread's.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use parking_lot::Mutex;

use super::{SharedSlot, body, lock, position_readable};

/// How often the thread reads while the panel wants the positions.
pub const EVERY: Duration = Duration::from_millis(250);
/// How long one request keeps the thread reading (the panel asks again while it is shown).
const WANTED_FOR: Duration = Duration::from_secs(1);

/// What reads every joint of the body: the buses' shared slots and each joint's bus, id and model.
#[derive(Clone)]
pub(super) struct PositionReader {
    slots: Vec<SharedSlot>,
    joints: Vec<(usize, u8, body::ServoModel, f64, f64)>,
}

impl PositionReader {
    pub(super) fn new(body: &body::BodyConfig, slots: Vec<SharedSlot>) -> Self {
        let joints = body
            .joints
            .iter()
            .map(|j| (body.bus_of(j), j.id, j.model, j.min_deg, j.max_deg))
            .collect();
        Self { slots, joints }
    }

    /// Every joint's present position in degrees, within its range; None where it cannot be read (an RC
    /// servo, a servo that does not answer, a bus lost).
    pub(super) fn read(&self) -> Vec<Option<f64>> {
        self.joints
            .iter()
            .map(|&(bus, id, model, lo, hi)| {
                if model == body::ServoModel::Rc {
                    return None;
                }
                let slot = self.slots.get(bus)?;
                let mut slot = lock(slot);
                let raw = slot.conn.as_mut()?.read_position(id).ok()?;
                position_readable(model, raw).then(|| model.raw_to_degrees(raw).clamp(lo, hi))
            })
            .collect()
    }
}

/// The reading thread and what it shares: the positions it last found, until when it is wanted, and the
/// word to end.
pub(super) struct Readback {
    reader: PositionReader,
    present: Arc<Mutex<Vec<Option<f64>>>>,
    wanted_until: Arc<Mutex<Option<Instant>>>,
    quit: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// Why the thread could not be started, said once.
    failed: Option<String>,
}

impl Readback {
    pub(super) fn new(reader: PositionReader) -> Self {
        let n = reader.joints.len();
        Self {
            reader,
            present: Arc::new(Mutex::new(vec![None; n])),
            wanted_until: Arc::new(Mutex::new(None)),
            quit: Arc::new(AtomicBool::new(false)),
            thread: None,
            failed: None,
        }
    }

    /// The panel wants the positions: the thread reads for the next second (started on the first request).
    /// Returns at once; an error only when the thread cannot be started (said once).
    pub(super) fn want(&mut self) -> Result<(), String> {
        *self.wanted_until.lock() = Instant::now().checked_add(WANTED_FOR);
        if self.thread.is_some() || self.failed.is_some() {
            return Ok(());
        }
        let (reader, present, wanted, quit) = (
            self.reader.clone(),
            self.present.clone(),
            self.wanted_until.clone(),
            self.quit.clone(),
        );
        let spawned = std::thread::Builder::new()
            .name("body readback".into())
            .spawn(move || {
                while !quit.load(Ordering::SeqCst) {
                    let wanted = wanted.lock().is_some_and(|until| Instant::now() < until);
                    if wanted {
                        let found = reader.read();
                        *present.lock() = found;
                    }
                    std::thread::park_timeout(EVERY);
                }
            });
        match spawned {
            Ok(t) => {
                self.thread = Some(t);
                Ok(())
            }
            Err(e) => {
                let why = format!("the Body panel's readback could not start: {e}");
                self.failed = Some(why.clone());
                Err(why)
            }
        }
    }

    /// The positions last found.
    pub(super) fn present(&self) -> Vec<Option<f64>> {
        self.present.lock().clone()
    }

    /// Positions read on the caller's own thread (a capture), kept as the last found.
    pub(super) fn set_present(&self, found: &[Option<f64>]) {
        self.present.lock().clone_from(&found.to_vec());
    }
}

impl Drop for Readback {
    fn drop(&mut self) {
        self.quit.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::bus::{BusError, RawGoal, ServoBus};
    use crate::robot::{Robot, RobotBody};
    use crate::session::parts::{Body, BodyEditor};

    /// A bus whose servos answer every ping and stand at their middle, and which notes the thread of every
    /// position read.
    struct Noting {
        readers: Arc<Mutex<Vec<String>>>,
    }

    impl ServoBus for Noting {
        fn ping(&mut self, _id: u8) -> Result<bool, BusError> {
            Ok(true)
        }
        fn read_position(&mut self, _id: u8) -> Result<i32, BusError> {
            let name = std::thread::current().name().unwrap_or("?").to_string();
            self.readers.lock().push(name);
            Ok(512)
        }
        fn write_goals(&mut self, _goals: &[RawGoal]) -> Result<(), BusError> {
            Ok(())
        }
        fn set_torque(&mut self, _ids: &[u8], _on: bool) -> Result<(), BusError> {
            Ok(())
        }
    }

    #[test]
    fn the_panels_readback_reads_the_servos_on_its_own_thread_never_the_callers() {
        let readers = Arc::new(Mutex::new(Vec::new()));
        let noted = readers.clone();
        let config = crate::body::BodyConfig::kaspar_1c().unwrap();
        let n = config.joints.len();
        let robot = Robot::connect(
            config,
            Box::new(move |_, _, _| {
                Ok(Box::new(Noting {
                    readers: noted.clone(),
                }) as Box<dyn ServoBus>)
            }),
        );
        let mut body = RobotBody::new(robot);
        readers.lock().clear();
        body.request_readback().unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        let present = loop {
            let (_, present) = body.editing_view().unwrap();
            if present.iter().all(Option::is_some) {
                break present;
            }
            assert!(Instant::now() < deadline, "no positions read: {present:?}");
            std::thread::sleep(Duration::from_millis(10));
        };
        assert_eq!(present.len(), n);
        let readers = readers.lock().clone();
        assert!(!readers.is_empty());
        assert!(
            readers.iter().all(|r| r == "body readback"),
            "read on: {readers:?}"
        );
    }
}
