//! The USB HID reader: a thread that opens the box by vendor and product id, reads its input reports with a
//! timeout (100 ms, so it never blocks for long), turns them into presses within the rate limit, and reopens
//! the box by itself when it is unplugged. Its state is shared for the window; its presses, and once a second
//! the count of presses the limit dropped, go to the session as commands.

use parking_lot::Mutex;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::buttons::{BoxMapping, ReportProcessor};
use crate::session::Command;

/// A connected HID device, as listed for the researcher to choose from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HidDeviceEntry {
    pub vendor_id: u16,
    pub product_id: u16,
    pub name: String,
}

/// The HID devices connected now.
pub fn list_devices() -> Result<Vec<HidDeviceEntry>, hidapi::HidError> {
    let api = hidapi::HidApi::new()?;
    let mut out: Vec<HidDeviceEntry> = api
        .device_list()
        .map(|d| HidDeviceEntry {
            vendor_id: d.vendor_id(),
            product_id: d.product_id(),
            name: format!(
                "{} {}",
                d.manufacturer_string().unwrap_or(""),
                d.product_string().unwrap_or("")
            )
            .trim()
            .to_string(),
        })
        .collect();
    out.sort_by_key(|d| (d.vendor_id, d.product_id));
    out.dedup();
    Ok(out)
}

/// The box's state for the status line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BoxState {
    Connected,
    Lost(String),
}

pub struct HidButtonBox {
    pub state: Arc<Mutex<BoxState>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl HidButtonBox {
    /// Starts reading the box; every press within the rate limit (and every malformed report and once a
    /// second the count of dropped presses, as warnings) goes to `sink`.
    pub fn spawn(
        vendor_id: u16,
        product_id: u16,
        mapping: BoxMapping,
        debounce: Duration,
        sink: Box<dyn Fn(Command) + Send>,
    ) -> Self {
        let state = Arc::new(Mutex::new(BoxState::Lost("not opened yet".into())));
        let stop = Arc::new(AtomicBool::new(false));
        let (st, sp) = (state.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("button box".into())
            .spawn(move || {
                let started = Instant::now();
                let mut processor = ReportProcessor::new(mapping, debounce);
                let set = |s: BoxState| *st.lock() = s;
                while !sp.load(Ordering::Relaxed) {
                    let device =
                        hidapi::HidApi::new().and_then(|api| api.open(vendor_id, product_id));
                    let device = match device {
                        Ok(d) => d,
                        Err(e) => {
                            set(BoxState::Lost(format!(
                                "{vendor_id:04x}:{product_id:04x}: {e}"
                            )));
                            std::thread::sleep(Duration::from_millis(500));
                            continue;
                        }
                    };
                    set(BoxState::Connected);
                    sink(Command::PartWarning {
                        part: crate::session::Part::ButtonBox,
                        message: format!("{vendor_id:04x}:{product_id:04x} connected"),
                    });
                    let mut buf = [0u8; 64];
                    while !sp.load(Ordering::Relaxed) {
                        match device.read_timeout(&mut buf, 100) {
                            Ok(0) => {}
                            Ok(n) => {
                                for cmd in processor.on_report(started.elapsed(), &buf[..n]) {
                                    sink(cmd);
                                }
                            }
                            Err(e) => {
                                let why = format!("unplugged or failed: {e}");
                                set(BoxState::Lost(why.clone()));
                                sink(Command::PartWarning {
                                    part: crate::session::Part::ButtonBox,
                                    message: why,
                                });
                                break;
                            }
                        }
                        // a stuck or chattering box: what the rate limit dropped, once a second
                        for cmd in processor.tick(started.elapsed()) {
                            sink(cmd);
                        }
                    }
                }
            })
            .ok();
        Self {
            state,
            stop,
            thread,
        }
    }

    pub fn state(&self) -> BoxState {
        self.state.lock().clone()
    }
}

impl Drop for HidButtonBox {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// What a tap has seen: how many reports, the newest, and an error that ended the reading.
/// What a [`ReportTap`] has read: how many reports came, the newest, and an error that ended the reading.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Tapped {
    pub seen: u64,
    pub latest: Vec<u8>,
    pub error: Option<String>,
}

/// Reads a device's raw reports for the learning step in the window: the newest report and how many came.
pub struct ReportTap {
    latest: Arc<Mutex<Tapped>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl ReportTap {
    pub fn open(vendor_id: u16, product_id: u16) -> Self {
        let latest = Arc::new(Mutex::new(Tapped::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (l, s) = (latest.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("box learning".into())
            .spawn(move || {
                let set_err = |e: String| l.lock().error = Some(e);
                let device =
                    match hidapi::HidApi::new().and_then(|api| api.open(vendor_id, product_id)) {
                        Ok(d) => d,
                        Err(e) => return set_err(e.to_string()),
                    };
                let mut buf = [0u8; 64];
                while !s.load(Ordering::Relaxed) {
                    match device.read_timeout(&mut buf, 100) {
                        Ok(0) => {}
                        Ok(n) => {
                            let mut g = l.lock();
                            g.seen += 1;
                            g.latest = buf[..n].to_vec();
                        }
                        Err(e) => return set_err(e.to_string()),
                    }
                }
            })
            .ok();
        Self {
            latest,
            stop,
            thread,
        }
    }

    /// What was read so far.
    pub fn latest(&self) -> Tapped {
        self.latest.lock().clone()
    }
}

impl Drop for ReportTap {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
