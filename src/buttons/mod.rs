//! The children's button box: HID input reports turned into green and red presses (a learned mapping of
//! report bits), boxes that are keyboards, and the learned boxes' file. Its rooms: the debounce that turns
//! contact bounce into recorded-and-ignored presses (`debounce.rs`), the rate limit (`rate.rs`), the original
//! Kaspar software's key-map files (`keymap.rs`), and the USB HID reader that reconnects by itself (`hid.rs`).
//! The parsing, the debounce and the rate limit are plain functions of bytes and an injected time, so recorded
//! reports test them.

mod debounce;
pub mod hid;
pub mod keymap;
pub mod rate;

pub use debounce::{Debouncer, Press, ReportProcessor, press_command};

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// One bit of an input report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReportBit {
    /// Byte index in the report (the report id, when the box uses one, is byte 0).
    pub byte: usize,
    pub mask: u8,
    /// The bit's value when the button is down.
    pub pressed_when_set: bool,
}

impl ReportBit {
    fn is_down(&self, report: &[u8]) -> bool {
        let set = report[self.byte] & self.mask != 0;
        set == self.pressed_when_set
    }
}

/// How one box reports its buttons.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum BoxMapping {
    /// A HID device with its own input reports.
    Report {
        /// The report id (first byte), if the box numbers its reports.
        report_id: Option<u8>,
        /// Reports shorter than this are malformed.
        min_len: usize,
        green: ReportBit,
        red: ReportBit,
    },
    /// A box that appears as a keyboard: its buttons are keys (egui key names, e.g. "G", "Num1", "Enter").
    Keyboard { green: String, red: String },
    /// A physical stop: one button of a HID device (a foot switch, a big mushroom button, or the stop button
    /// of the children's box itself, read alongside it). Each press stops the robot, latched.
    StopSwitch {
        report_id: Option<u8>,
        min_len: usize,
        stop: ReportBit,
    },
    /// A physical stop on a device that types keys: this key stops the robot.
    StopKey { key: String },
}

impl BoxMapping {
    /// Whether this is a stop (rather than the children's green and red).
    pub fn is_stop(&self) -> bool {
        matches!(
            self,
            BoxMapping::StopSwitch { .. } | BoxMapping::StopKey { .. }
        )
    }
}

/// A learned box, saved under its USB ids.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LearnedBox {
    pub vendor_id: u16,
    pub product_id: u16,
    pub name: String,
    pub mapping: BoxMapping,
}

/// Every learned box.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BoxRegistry {
    pub boxes: Vec<LearnedBox>,
}

/// What went wrong with the file of learned boxes.
#[derive(Debug, thiserror::Error)]
pub enum BoxFileError {
    #[error("reading {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A syntax error, with the file, line and column.
    #[error("{}: {error}", path.display())]
    Syntax {
        path: PathBuf,
        error: Box<ron::error::SpannedError>,
    },
    #[error("writing {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Output(#[from] crate::files::OutputError),
    #[error("the list of boxes as RON: {0}")]
    Serialize(ron::Error),
    #[error(
        "{} cannot be read, so the new box was not saved there (fix or move the file, then learn again)",
        path.display()
    )]
    NotSaved {
        path: PathBuf,
        #[source]
        source: Box<BoxFileError>,
    },
}

/// Why a box (or a stop switch) could not be learned from the reports recorded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LearnError {
    #[error("no report was recorded")]
    NoReport,
    #[error("pressing {0} changed no bit of the report: press it again, firmly")]
    NoChange(&'static str),
    #[error("green and red changed the same bit: the box does not tell them apart")]
    SameBit,
}

impl BoxRegistry {
    pub fn load(path: &Path) -> Result<Self, BoxFileError> {
        if !path.exists() {
            return Ok(Self::default());
        }
        let text = crate::files::read_text(path).map_err(|source| BoxFileError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        ron::from_str(&text).map_err(|error| BoxFileError::Syntax {
            path: path.to_path_buf(),
            error: Box::new(error),
        })
    }

    pub fn save(&self, path: &Path) -> Result<(), BoxFileError> {
        let write = |source| BoxFileError::Write {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            crate::files::create_dir(dir)?;
        }
        let text = ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .map_err(BoxFileError::Serialize)?;
        // complete or not at all: a temporary file renamed over the old one
        let mut out = crate::files::create(path, &[], true)?;
        std::io::Write::write_all(&mut out, text.as_bytes()).map_err(write)?;
        out.commit()?;
        Ok(())
    }

    /// Adds a learned box to the file at `path`, keeping every box already there. A file that cannot be
    /// read is left as it is and the box is not saved: learning never replaces a list it could not read.
    pub fn add_to_file(path: &Path, learned: LearnedBox) -> Result<Self, BoxFileError> {
        let mut registry = Self::load(path).map_err(|e| BoxFileError::NotSaved {
            path: path.to_path_buf(),
            source: Box::new(e),
        })?;
        registry.insert(learned);
        registry.save(path)?;
        Ok(registry)
    }

    /// Adds or replaces the box with these ids and this role (a device can be both the children's box and,
    /// through another of its buttons, the stop).
    pub fn insert(&mut self, learned: LearnedBox) {
        self.boxes.retain(|b| {
            (b.vendor_id, b.product_id, b.mapping.is_stop())
                != (
                    learned.vendor_id,
                    learned.product_id,
                    learned.mapping.is_stop(),
                )
        });
        self.boxes.push(learned);
    }

    /// The children's box with these ids.
    pub fn find(&self, vendor_id: u16, product_id: u16) -> Option<&LearnedBox> {
        self.boxes.iter().find(|b| {
            (b.vendor_id, b.product_id) == (vendor_id, product_id) && !b.mapping.is_stop()
        })
    }

    /// The stop learned on the device with these ids.
    pub fn find_stop(&self, vendor_id: u16, product_id: u16) -> Option<&LearnedBox> {
        self.boxes
            .iter()
            .find(|b| (b.vendor_id, b.product_id) == (vendor_id, product_id) && b.mapping.is_stop())
    }
}

/// Why a report was not used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReportError {
    #[error("report of {len} bytes is too short (the box's reports have at least {min})")]
    TooShort { len: usize, min: usize },
    #[error("report id {got} is not the box's ({want})")]
    UnknownReportId { got: u8, want: u8 },
    #[error("this box is a keyboard: its presses are keys, not reports")]
    KeyboardBox,
}

/// Which buttons a report holds down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Buttons {
    pub green: bool,
    pub red: bool,
    pub stop: bool,
}

/// Reads the buttons out of one input report.
pub fn parse_report(mapping: &BoxMapping, report: &[u8]) -> Result<Buttons, ReportError> {
    if let BoxMapping::StopSwitch {
        report_id,
        min_len,
        stop,
    } = mapping
    {
        check_report(report, *min_len, &[stop], *report_id)?;
        return Ok(Buttons {
            stop: stop.is_down(report),
            ..Buttons::default()
        });
    }
    let BoxMapping::Report {
        report_id,
        min_len,
        green,
        red,
    } = mapping
    else {
        return Err(ReportError::KeyboardBox);
    };
    let need = (*min_len).max(green.byte + 1).max(red.byte + 1);
    if report.len() < need {
        return Err(ReportError::TooShort {
            len: report.len(),
            min: need,
        });
    }
    if let Some(id) = report_id
        && report[0] != *id
    {
        return Err(ReportError::UnknownReportId {
            got: report[0],
            want: *id,
        });
    }
    Ok(Buttons {
        green: green.is_down(report),
        red: red.is_down(report),
        stop: false,
    })
}

fn check_report(
    report: &[u8],
    min_len: usize,
    bits: &[&ReportBit],
    report_id: Option<u8>,
) -> Result<(), ReportError> {
    let need = bits.iter().fold(min_len, |n, b| n.max(b.byte + 1));
    if report.len() < need {
        return Err(ReportError::TooShort {
            len: report.len(),
            min: need,
        });
    }
    match report_id {
        Some(id) if report[0] != id => Err(ReportError::UnknownReportId {
            got: report[0],
            want: id,
        }),
        _ => Ok(()),
    }
}

/// Learns a stop switch from a report with nothing pressed and one with the stop held down: the bit that
/// changed (either polarity).
pub fn learn_stop_switch(idle: &[u8], down: &[u8]) -> Result<BoxMapping, LearnError> {
    let len = idle.len().min(down.len());
    for byte in 0..len {
        let changed = idle[byte] ^ down[byte];
        if changed != 0 {
            let mask = 1u8 << changed.trailing_zeros();
            let report_id = (byte > 0 && down[0] == idle[0] && down[0] != 0).then_some(down[0]);
            return Ok(BoxMapping::StopSwitch {
                report_id,
                min_len: len,
                stop: ReportBit {
                    byte,
                    mask,
                    pressed_when_set: down[byte] & mask != 0,
                },
            });
        }
    }
    Err(LearnError::NoChange("the stop"))
}

/// Derives a mapping from a report with the green button down and one with the red button down (and, when
/// recorded, one with nothing pressed, which also tells the bits' polarity).
pub fn learn_mapping(
    idle: Option<&[u8]>,
    green_down: &[u8],
    red_down: &[u8],
) -> Result<BoxMapping, LearnError> {
    let len = green_down.len().min(red_down.len());
    if len == 0 {
        return Err(LearnError::NoReport);
    }
    let find = |pressed: &[u8], other: &[u8]| -> Option<ReportBit> {
        for byte in 0..len {
            // against the idle report any changed bit counts (either polarity); without it, the bits this
            // press sets and the other does not (active high, the usual case)
            let changed = match idle.and_then(|i| i.get(byte).copied()) {
                Some(base) => pressed[byte] ^ base,
                None => pressed[byte] & !other[byte],
            };
            if changed != 0 {
                let mask = 1u8 << changed.trailing_zeros();
                return Some(ReportBit {
                    byte,
                    mask,
                    pressed_when_set: pressed[byte] & mask != 0,
                });
            }
        }
        None
    };
    let Some(green) = find(green_down, red_down) else {
        return Err(LearnError::NoChange("green"));
    };
    let Some(red) = find(red_down, green_down) else {
        return Err(LearnError::NoChange("red"));
    };
    if (green.byte, green.mask) == (red.byte, red.mask) {
        return Err(LearnError::SameBit);
    }
    // a leading byte that is the same in every report and not a button is the report id
    let report_id =
        (green.byte > 0 && red.byte > 0 && green_down[0] == red_down[0] && green_down[0] != 0)
            .then_some(green_down[0]);
    Ok(BoxMapping::Report {
        report_id,
        min_len: len,
        green,
        red,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::game::Feedback;
    use crate::session::Command;
    use std::time::Duration;

    /// A box with report id 1, green on byte 1 bit 0, red on byte 1 bit 1 (active high).
    fn mapping() -> BoxMapping {
        learn_mapping(Some(&[1, 0, 0]), &[1, 0b01, 0], &[1, 0b10, 0]).unwrap()
    }

    /// Learning a box never replaces a `boxes.ron` it cannot read (it used to overwrite it with the new box
    /// alone), and keeps the boxes of one it can.
    #[test]
    fn learning_keeps_the_boxes_file_it_cannot_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("boxes.ron");
        let learned = |pid| LearnedBox {
            vendor_id: 1,
            product_id: pid,
            name: "box".into(),
            mapping: mapping(),
        };
        std::fs::write(&path, "(boxes: [ this is not ron").unwrap();
        let e = BoxRegistry::add_to_file(&path, learned(2)).unwrap_err();
        assert!(matches!(&e, BoxFileError::NotSaved { .. }), "{e}");
        assert!(crate::files::chain(&e).contains("was not saved"), "{e}");
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "(boxes: [ this is not ron"
        );
        std::fs::remove_file(&path).unwrap();
        BoxRegistry::add_to_file(&path, learned(2)).unwrap();
        let r = BoxRegistry::add_to_file(&path, learned(3)).unwrap();
        assert_eq!(r.boxes.len(), 2);
        assert_eq!(BoxRegistry::load(&path).unwrap(), r);
    }

    /// A foot switch learned from its idle report and one with the pedal down (active low, as some are):
    /// every press stops, none is debounced away, and a box learned on the same device keeps its own entry.
    #[test]
    fn a_learned_stop_switch_stops_on_every_press() {
        let stop = learn_stop_switch(&[2, 0xff], &[2, 0xfb]).unwrap();
        assert_eq!(
            stop,
            BoxMapping::StopSwitch {
                report_id: Some(2),
                min_len: 2,
                stop: ReportBit {
                    byte: 1,
                    mask: 0x04,
                    pressed_when_set: false
                }
            }
        );
        assert!(learn_stop_switch(&[2, 0], &[2, 0]).is_err());
        let mut p = ReportProcessor::new(stop.clone(), Duration::from_millis(30));
        let at = Duration::from_millis;
        assert_eq!(p.on_report(at(0), &[2, 0xff]), vec![]);
        assert_eq!(p.on_report(at(1), &[2, 0xfb]), vec![Command::Stop]);
        assert_eq!(p.on_report(at(2), &[2, 0xfb]), vec![], "held: one stop");
        assert_eq!(p.on_report(at(3), &[2, 0xff]), vec![]);
        assert_eq!(
            p.on_report(at(4), &[2, 0xfb]),
            vec![Command::Stop],
            "a second press within the debounce window stops too"
        );
        let mut reg = BoxRegistry::default();
        reg.insert(LearnedBox {
            vendor_id: 1,
            product_id: 2,
            name: "box".into(),
            mapping: mapping(),
        });
        reg.insert(LearnedBox {
            vendor_id: 1,
            product_id: 2,
            name: "box".into(),
            mapping: stop.clone(),
        });
        assert_eq!(reg.find(1, 2).unwrap().mapping, mapping());
        assert_eq!(reg.find_stop(1, 2).unwrap().mapping, stop);
    }

    #[test]
    fn learning_from_recorded_reports() {
        let m = mapping();
        assert_eq!(
            m,
            BoxMapping::Report {
                report_id: Some(1),
                min_len: 3,
                green: ReportBit {
                    byte: 1,
                    mask: 1,
                    pressed_when_set: true
                },
                red: ReportBit {
                    byte: 1,
                    mask: 2,
                    pressed_when_set: true
                },
            }
        );
        // active-low box without a report id: the idle report has the bits set
        let low = learn_mapping(Some(&[0xFF, 0x00]), &[0xFE, 0x00], &[0xFD, 0x00]).unwrap();
        let BoxMapping::Report {
            green,
            red,
            report_id,
            ..
        } = low
        else {
            panic!()
        };
        assert!(!green.pressed_when_set && !red.pressed_when_set);
        assert_eq!((green.mask, red.mask, report_id), (1, 2, None));
        // two reports alone, active high
        assert!(learn_mapping(None, &[0, 4], &[0, 8]).is_ok());
        assert!(learn_mapping(None, &[0, 4], &[0, 4]).is_err());
    }

    #[test]
    fn learned_boxes_are_saved_and_reloaded() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("boxes.ron");
        let mut reg = BoxRegistry::load(&path).unwrap();
        assert!(reg.boxes.is_empty());
        reg.insert(LearnedBox {
            vendor_id: 0x16c0,
            product_id: 0x05df,
            name: "two big buttons".into(),
            mapping: mapping(),
        });
        reg.insert(LearnedBox {
            vendor_id: 0x1234,
            product_id: 0x0001,
            name: "keypad".into(),
            mapping: BoxMapping::Keyboard {
                green: "Num1".into(),
                red: "Num3".into(),
            },
        });
        reg.save(&path).unwrap();
        let back = BoxRegistry::load(&path).unwrap();
        assert_eq!(back, reg);
        assert_eq!(back.find(0x16c0, 0x05df).unwrap().mapping, mapping());
        // learning the same box again replaces it
        let mut again = back.clone();
        again.insert(LearnedBox {
            name: "renamed".into(),
            ..back.boxes[0].clone()
        });
        assert_eq!(again.boxes.len(), 2);
    }

    #[test]
    fn reports_presses_releases_and_both() {
        let m = mapping();
        assert_eq!(
            parse_report(&m, &[1, 0, 0]),
            Ok(Buttons {
                green: false,
                red: false,
                stop: false
            })
        );
        assert_eq!(
            parse_report(&m, &[1, 1, 0]),
            Ok(Buttons {
                green: true,
                red: false,
                stop: false
            })
        );
        assert_eq!(
            parse_report(&m, &[1, 2, 0]),
            Ok(Buttons {
                green: false,
                red: true,
                stop: false
            })
        );
        assert_eq!(
            parse_report(&m, &[1, 3, 0]),
            Ok(Buttons {
                green: true,
                red: true,
                stop: false
            })
        );
        // other bits do not matter
        assert_eq!(parse_report(&m, &[1, 0xF0, 0x55]), Ok(Buttons::default()));
    }

    #[test]
    fn malformed_reports_are_refused_without_panic() {
        let m = mapping();
        assert_eq!(
            parse_report(&m, &[]),
            Err(ReportError::TooShort { len: 0, min: 3 })
        );
        assert_eq!(
            parse_report(&m, &[1, 1]),
            Err(ReportError::TooShort { len: 2, min: 3 })
        );
        assert_eq!(
            parse_report(&m, &[2, 1, 0]),
            Err(ReportError::UnknownReportId { got: 2, want: 1 })
        );
        let kb = BoxMapping::Keyboard {
            green: "G".into(),
            red: "R".into(),
        };
        assert_eq!(parse_report(&kb, &[1, 1, 0]), Err(ReportError::KeyboardBox));
        // any bytes at all
        for len in 0..8 {
            for seed in 0..64u8 {
                let r: Vec<u8> = (0..len)
                    .map(|i| seed.wrapping_mul(31).wrapping_add(i as u8))
                    .collect();
                let _ = parse_report(&m, &r);
            }
        }
    }

    #[test]
    fn bounce_within_the_window_is_not_a_new_press() {
        let ms = Duration::from_millis;
        let mut d = Debouncer::new(ms(30));
        let g = Buttons {
            green: true,
            red: false,
            stop: false,
        };
        let up = Buttons::default();
        assert_eq!(d.update(ms(0), g), vec![Press::Accepted(Feedback::Green)]);
        assert!(d.update(ms(2), up).is_empty());
        assert_eq!(d.update(ms(4), g), vec![Press::Bounce(Feedback::Green)]);
        assert!(d.update(ms(6), up).is_empty());
        // held down: no new press
        assert_eq!(d.update(ms(100), g), vec![Press::Accepted(Feedback::Green)]);
        assert!(d.update(ms(150), g).is_empty());
        // both at once
        let both = Buttons {
            green: true,
            red: true,
            stop: false,
        };
        assert!(d.update(ms(200), up).is_empty());
        assert_eq!(
            d.update(ms(300), both),
            vec![
                Press::Accepted(Feedback::Green),
                Press::Accepted(Feedback::Red)
            ]
        );
    }
}
