//! The HID devices the window offers to learn as a button box or a stop switch: listed on a thread of their
//! own and read by a [`ReportTap`] (its own thread too), so that no frame of the window waits for, or opens,
//! a device. The window asks (`find`, `tap`) and reads what is known (`take_found`, `tapped`).

use std::sync::mpsc::{self, Receiver};

use crate::buttons::hid::{HidDeviceEntry, ReportTap, Tapped, list_devices};

/// The list of devices, once the search ended: the devices, or why there are none.
pub type Found = Result<Vec<HidDeviceEntry>, String>;

/// The window's way to the HID devices.
#[derive(Default)]
pub struct DeviceFinder {
    /// The search under way.
    searching: Option<Receiver<Found>>,
    tap: Option<ReportTap>,
}

impl DeviceFinder {
    /// Starts a search for the devices connected now (an earlier one's answer is dropped).
    pub fn find(&mut self) {
        let (tx, rx) = mpsc::channel();
        let failed = tx.clone();
        let spawned = std::thread::Builder::new()
            .name("device search".into())
            .spawn(move || {
                let _ = tx.send(list_devices().map_err(|e| e.to_string()));
            });
        if let Err(e) = spawned {
            // said at the next look, as a search's answer
            let _ = failed.send(Err(format!("the device search did not start: {e}")));
        }
        self.searching = Some(rx);
    }

    /// Whether a search is under way.
    pub fn is_searching(&self) -> bool {
        self.searching.is_some()
    }

    /// The newest search's answer, once it came: `Some` exactly once per search.
    pub fn take_found(&mut self) -> Option<Found> {
        let rx = self.searching.as_ref()?;
        match rx.try_recv() {
            Ok(found) => {
                self.searching = None;
                Some(found)
            }
            Err(mpsc::TryRecvError::Empty) => None,
            Err(mpsc::TryRecvError::Disconnected) => {
                self.searching = None;
                Some(Err("the device search ended without an answer".into()))
            }
        }
    }

    /// Starts reading a device's raw reports (for learning its buttons); `None` stops.
    pub fn tap(&mut self, device: Option<(u16, u16)>) {
        self.tap = device.map(|(vendor_id, product_id)| ReportTap::open(vendor_id, product_id));
    }

    /// What the tapped device sent so far (nothing when none is tapped).
    pub fn tapped(&self) -> Tapped {
        self.tap.as_ref().map(ReportTap::latest).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A search answers once (the devices, or why there are none), and then there is nothing more to take.
    #[test]
    fn a_search_answers_exactly_once() {
        let mut finder = DeviceFinder::default();
        assert!(finder.take_found().is_none(), "no search yet");
        finder.find();
        assert!(finder.is_searching());
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        let found = loop {
            if let Some(f) = finder.take_found() {
                break f;
            }
            assert!(
                std::time::Instant::now() < deadline,
                "the search never answered"
            );
            std::thread::sleep(std::time::Duration::from_millis(5));
        };
        assert!(found.is_ok() || found.is_err_and(|e| !e.is_empty()));
        assert!(!finder.is_searching());
        assert!(finder.take_found().is_none(), "answered twice");
        assert_eq!(finder.tapped(), Tapped::default(), "nothing tapped");
    }
}
