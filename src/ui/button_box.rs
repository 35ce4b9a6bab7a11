//! The children's button box in the console: choosing a known box and learning a new one step by step. The
//! devices are found and read through [`DeviceFinder`], never opened by a frame.

use super::*;
use crate::buttons::hid::HidDeviceEntry;
use crate::run::devices::DeviceFinder;
use crate::run::live::ButtonBoxOptions;

/// The learning step of a new button box.
pub(super) struct Learning {
    vendor_id: u16,
    product_id: u16,
    name: String,
    step: LearnStep,
}

/// The Button box section: the devices found, the boxes learned before, and a box being learned.
pub(super) struct BoxPanel {
    /// Where learned boxes are saved.
    pub path: std::path::PathBuf,
    finder: DeviceFinder,
    devices: Vec<HidDeviceEntry>,
    registry: BoxRegistry,
    device_error: Option<String>,
    learning: Option<Learning>,
    message: Option<String>,
}

impl Default for BoxPanel {
    fn default() -> Self {
        Self {
            path: std::path::PathBuf::from("boxes.ron"),
            finder: DeviceFinder::default(),
            devices: Vec::new(),
            registry: BoxRegistry::default(),
            device_error: None,
            learning: None,
            message: None,
        }
    }
}

pub(super) enum LearnStep {
    Release,
    Green {
        idle: Vec<u8>,
        seen: u64,
    },
    Red {
        idle: Vec<u8>,
        green: Vec<u8>,
    },
    GreenKey,
    RedKey {
        green: String,
    },
    /// Learning a stop switch: nothing pressed, then the stop held down.
    StopRelease,
    StopPress {
        idle: Vec<u8>,
        seen: u64,
    },
    /// Learning the stop key of a device that types keys.
    StopKey,
}

impl BoxPanel {
    /// Choosing and learning the children's button box (or a stop switch): the device chosen, to use from
    /// the next session on.
    pub fn ui(
        &mut self,
        ui: &mut egui::Ui,
        button_box: Option<&ButtonBoxOptions>,
        stop_switch: Option<&ButtonBoxOptions>,
    ) -> Option<ButtonBoxOptions> {
        let mut used = None;
        ui.collapsing("Button box", |ui| {
            match button_box {
                Some(b) => ui.label(format!("using {:04x}:{:04x}", b.vendor_id, b.product_id)),
                None => ui.label("none: the window's buttons and keys give the feedback"),
            };
            match stop_switch {
                Some(b) => ui.label(format!(
                    "stop switch {:04x}:{:04x}",
                    b.vendor_id, b.product_id
                )),
                None => ui.label("no stop switch: Esc and STOP ROBOT stop Kaspar"),
            };
            if let Some(m) = &self.message {
                ui.label(m);
            }
            if self.learning.is_some() {
                used = self.learning_ui(ui);
                return;
            }
            if ui
                .add_enabled(!self.finder.is_searching(), egui::Button::new("Find boxes"))
                .clicked()
            {
                self.finder.find();
            }
            if self.finder.is_searching() {
                ui.label("looking for devices...");
                ui.ctx().request_repaint_after(Duration::from_millis(50));
            }
            if let Some(found) = self.finder.take_found() {
                self.found(found);
            }
            if let Some(e) = &self.device_error {
                ui.colored_label(egui::Color32::RED, e);
            }
            let registry = &self.registry;
            let mut chosen = None;
            for d in &self.devices {
                ui.horizontal(|ui| {
                    ui.label(format!(
                        "{:04x}:{:04x} {}",
                        d.vendor_id, d.product_id, d.name
                    ));
                    if let Some(known) = registry.find(d.vendor_id, d.product_id)
                        && ui.button("Use").clicked()
                    {
                        chosen = Some((d.clone(), Some(known.mapping.clone()), None));
                    }
                    if let Some(known) = registry.find_stop(d.vendor_id, d.product_id)
                        && ui.button("Use as stop").clicked()
                    {
                        chosen = Some((d.clone(), Some(known.mapping.clone()), None));
                    }
                    if ui.button("Learn").clicked() {
                        chosen = Some((d.clone(), None, Some(LearnStep::Release)));
                    }
                    if ui.button("Learn as keyboard").clicked() {
                        chosen = Some((d.clone(), None, Some(LearnStep::GreenKey)));
                    }
                    if ui
                        .button("Learn as stop")
                        .on_hover_text("a foot switch, a big button, or a third button of the box")
                        .clicked()
                    {
                        chosen = Some((d.clone(), None, Some(LearnStep::StopRelease)));
                    }
                    if ui.button("Learn stop key").clicked() {
                        chosen = Some((d.clone(), None, Some(LearnStep::StopKey)));
                    }
                });
            }
            if let Some((d, known, step)) = chosen {
                match (known, step) {
                    (Some(mapping), _) => used = Some(use_box(d.vendor_id, d.product_id, mapping)),
                    (None, Some(step)) => {
                        let keys = matches!(step, LearnStep::GreenKey | LearnStep::StopKey);
                        self.finder
                            .tap((!keys).then_some((d.vendor_id, d.product_id)));
                        self.learning = Some(Learning {
                            vendor_id: d.vendor_id,
                            product_id: d.product_id,
                            name: d.name.clone(),
                            step,
                        });
                    }
                    (None, None) => {}
                }
            }
        });
        used
    }

    /// The search's answer: the devices, and the boxes learned before (read from disk here, once, not in
    /// every frame the list is shown).
    fn found(&mut self, found: crate::run::devices::Found) {
        match found {
            Ok(d) => {
                self.message = d.is_empty().then(|| {
                    "No HID device found: is the box plugged in, and readable (see the udev rule in the guide's Installing chapter)?"
                        .to_string()
                });
                self.registry = match BoxRegistry::load(&self.path) {
                    Ok(r) => r,
                    Err(e) => {
                        self.message = Some(crate::files::chain(&e));
                        BoxRegistry::default()
                    }
                };
                self.devices = d;
                self.device_error = None;
            }
            Err(e) => self.device_error = Some(e),
        }
    }

    fn learning_ui(&mut self, ui: &mut egui::Ui) -> Option<ButtonBoxOptions> {
        let crate::buttons::hid::Tapped {
            seen,
            latest,
            error,
        } = self.finder.tapped();
        let l = self.learning.as_mut()?;
        if let Some(e) = error {
            ui.colored_label(egui::Color32::RED, format!("the box cannot be read: {e}"));
        }
        let key_pressed = ui.input(|i| {
            i.events.iter().find_map(|e| match e {
                egui::Event::Key {
                    key, pressed: true, ..
                } => Some(key.name().to_string()),
                _ => None,
            })
        });
        let (next, done) = l.step.ui(ui, &latest, seen, key_pressed);
        if let Some(n) = next {
            l.step = n;
        }
        if ui.button("Cancel").clicked() {
            self.learning = None;
            self.finder.tap(None);
            return None;
        }
        ui.ctx().request_repaint_after(Duration::from_millis(50));
        let mapping = done?;
        let (vid, pid, name) = (l.vendor_id, l.product_id, l.name.clone());
        self.learning = None;
        self.finder.tap(None);
        let learned = LearnedBox {
            vendor_id: vid,
            product_id: pid,
            name,
            mapping: mapping.clone(),
        };
        self.message = Some(match BoxRegistry::add_to_file(&self.path, learned) {
            Ok(registry) => {
                self.registry = registry;
                format!(
                    "learned {vid:04x}:{pid:04x}, saved to {}",
                    self.path.display()
                )
            }
            Err(e) => format!(
                "learned for this session, but not saved: {}",
                crate::files::chain(&e)
            ),
        });
        Some(use_box(vid, pid, mapping))
    }
}

impl LearnStep {
    /// The step's instruction; the step that follows (a press was seen, Next clicked) and the mapping once
    /// learned.
    fn ui(
        &self,
        ui: &mut egui::Ui,
        latest: &[u8],
        seen: u64,
        key_pressed: Option<String>,
    ) -> (Option<LearnStep>, Option<BoxMapping>) {
        let mut done: Option<BoxMapping> = None;
        let next = match self {
            LearnStep::Release => {
                ui.label(egui::RichText::new("Release both buttons, then press Next.").size(16.0));
                ui.button("Next").clicked().then(|| LearnStep::Green {
                    idle: latest.to_vec(),
                    seen,
                })
            }
            LearnStep::Green { idle, seen: before } => {
                ui.label(
                    egui::RichText::new("Press the green button")
                        .size(18.0)
                        .strong(),
                );
                (seen > *before && !latest.is_empty() && latest != idle.as_slice()).then(|| {
                    LearnStep::Red {
                        idle: idle.clone(),
                        green: latest.to_vec(),
                    }
                })
            }
            LearnStep::Red { idle, green } => {
                ui.label(
                    egui::RichText::new("Press the red button")
                        .size(18.0)
                        .strong(),
                );
                if !latest.is_empty() && latest != idle.as_slice() && latest != green.as_slice() {
                    let idle_ref = (!idle.is_empty()).then_some(idle.as_slice());
                    match learn_mapping(idle_ref, green, latest) {
                        Ok(m) => done = Some(m),
                        Err(e) => {
                            ui.colored_label(egui::Color32::RED, e.to_string());
                        }
                    }
                }
                None
            }
            LearnStep::GreenKey => {
                ui.label(
                    egui::RichText::new("Press the green button (the box types a key)")
                        .size(16.0)
                        .strong(),
                );
                key_pressed.clone().map(|k| LearnStep::RedKey { green: k })
            }
            LearnStep::RedKey { green } => {
                ui.label(
                    egui::RichText::new("Press the red button")
                        .size(16.0)
                        .strong(),
                );
                if let Some(k) = key_pressed.filter(|k| k != green) {
                    done = Some(BoxMapping::Keyboard {
                        green: green.clone(),
                        red: k,
                    });
                }
                None
            }
            LearnStep::StopRelease => {
                ui.label(
                    egui::RichText::new("Leave the stop button up, then press Next.").size(16.0),
                );
                ui.button("Next").clicked().then(|| LearnStep::StopPress {
                    idle: latest.to_vec(),
                    seen,
                })
            }
            LearnStep::StopPress { idle, seen: before } => {
                ui.label(
                    egui::RichText::new("Press the stop button")
                        .size(18.0)
                        .strong(),
                );
                if seen > *before && !latest.is_empty() && latest != idle.as_slice() {
                    match crate::buttons::learn_stop_switch(idle, latest) {
                        Ok(m) => done = Some(m),
                        Err(e) => {
                            ui.colored_label(egui::Color32::RED, e.to_string());
                        }
                    }
                }
                None
            }
            LearnStep::StopKey => {
                ui.label(
                    egui::RichText::new("Press the stop button (the device types a key)")
                        .size(16.0)
                        .strong(),
                );
                if let Some(key) = key_pressed.filter(|k| k != "Escape") {
                    done = Some(BoxMapping::StopKey { key });
                }
                None
            }
        };
        (next, done)
    }
}

/// A learned device's options: as the children's box, or as the stop (its mapping says which).
fn use_box(vendor_id: u16, product_id: u16, mapping: BoxMapping) -> ButtonBoxOptions {
    ButtonBoxOptions {
        vendor_id,
        product_id,
        debounce: Duration::from_millis(30),
        mapping,
    }
}
