//! The children's button box in the console: choosing a known box and learning a new one step by step.

use super::*;

/// The learning step of a new button box.
pub(super) struct Learning {
    vendor_id: u16,
    product_id: u16,
    name: String,
    /// None for a box that appears as a keyboard.
    tap: Option<crate::buttons::hid::ReportTap>,
    step: LearnStep,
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

impl ConsoleApp {
    /// Choosing and learning the children's button box.
    pub(super) fn box_section(&mut self, ui: &mut egui::Ui) {
        ui.collapsing("Button box", |ui| {
            match &self.defaults.button_box {
                Some(b) => ui.label(format!("using {:04x}:{:04x}", b.vendor_id, b.product_id)),
                None => ui.label("none: the window's buttons and keys give the feedback"),
            };
            match &self.defaults.stop_switch {
                Some(b) => ui.label(format!(
                    "stop switch {:04x}:{:04x}",
                    b.vendor_id, b.product_id
                )),
                None => ui.label("no stop switch: Esc and STOP ROBOT stop Kaspar"),
            };
            if let Some(m) = &self.box_message {
                ui.label(m);
            }
            if self.learning.is_some() {
                self.learning_ui(ui);
                return;
            }
            if ui.button("Find boxes").clicked() {
                match crate::buttons::hid::list_devices() {
                    Ok(d) => {
                        // read from disk here, once, not in every frame the list is shown
                        self.box_message = d.is_empty().then(|| {
                            "No HID device found: is the box plugged in, and readable (see the udev rule in the README)?"
                                .to_string()
                        });
                        self.registry = match BoxRegistry::load(&self.boxes_path) {
                            Ok(r) => r,
                            Err(e) => {
                                self.box_message = Some(crate::files::chain(&e));
                                BoxRegistry::default()
                            }
                        };
                        self.devices = d;
                        self.device_error = None;
                    }
                    Err(e) => self.device_error = Some(e.to_string()),
                }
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
                    (Some(mapping), _) => self.use_box(d.vendor_id, d.product_id, mapping),
                    (None, Some(step)) => {
                        let keys = matches!(step, LearnStep::GreenKey | LearnStep::StopKey);
                        self.learning = Some(Learning {
                            vendor_id: d.vendor_id,
                            product_id: d.product_id,
                            name: d.name.clone(),
                            tap: (!keys).then(|| {
                                crate::buttons::hid::ReportTap::open(d.vendor_id, d.product_id)
                            }),
                            step,
                        })
                    }
                    (None, None) => {}
                }
            }
        });
    }

    /// Uses a learned device: as the children's box, or as the stop.
    pub(super) fn use_box(&mut self, vendor_id: u16, product_id: u16, mapping: BoxMapping) {
        let options = crate::run::live::ButtonBoxOptions {
            vendor_id,
            product_id,
            debounce: Duration::from_millis(30),
            mapping,
        };
        if options.mapping.is_stop() {
            self.defaults.stop_switch = Some(options);
        } else {
            self.defaults.button_box = Some(options);
        }
    }

    pub(super) fn learning_ui(&mut self, ui: &mut egui::Ui) {
        let Some(l) = self.learning.as_mut() else {
            return;
        };
        let (seen, latest, error) = l
            .tap
            .as_ref()
            .map(super::super::buttons::hid::ReportTap::latest)
            .unwrap_or_default();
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
        let mut done: Option<BoxMapping> = None;
        let next = match &l.step {
            LearnStep::Release => {
                ui.label(egui::RichText::new("Release both buttons, then press Next.").size(16.0));
                ui.button("Next").clicked().then(|| LearnStep::Green {
                    idle: latest.clone(),
                    seen,
                })
            }
            LearnStep::Green { idle, seen: before } => {
                ui.label(
                    egui::RichText::new("Press the green button")
                        .size(18.0)
                        .strong(),
                );
                (seen > *before && !latest.is_empty() && latest != *idle).then(|| LearnStep::Red {
                    idle: idle.clone(),
                    green: latest.clone(),
                })
            }
            LearnStep::Red { idle, green } => {
                ui.label(
                    egui::RichText::new("Press the red button")
                        .size(18.0)
                        .strong(),
                );
                if !latest.is_empty() && latest != *idle && latest != *green {
                    let idle_ref = (!idle.is_empty()).then_some(idle.as_slice());
                    match learn_mapping(idle_ref, green, &latest) {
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
                    idle: latest.clone(),
                    seen,
                })
            }
            LearnStep::StopPress { idle, seen: before } => {
                ui.label(
                    egui::RichText::new("Press the stop button")
                        .size(18.0)
                        .strong(),
                );
                if seen > *before && !latest.is_empty() && latest != *idle {
                    match crate::buttons::learn_stop_switch(idle, &latest) {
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
        if let Some(n) = next {
            l.step = n;
        }
        if ui.button("Cancel").clicked() {
            self.learning = None;
            return;
        }
        if let Some(mapping) = done {
            let (vid, pid, name) = (l.vendor_id, l.product_id, l.name.clone());
            self.learning = None;
            let learned = LearnedBox {
                vendor_id: vid,
                product_id: pid,
                name,
                mapping: mapping.clone(),
            };
            self.box_message = Some(match BoxRegistry::add_to_file(&self.boxes_path, learned) {
                Ok(registry) => {
                    self.registry = registry;
                    format!(
                        "learned {vid:04x}:{pid:04x}, saved to {}",
                        self.boxes_path.display()
                    )
                }
                Err(e) => format!(
                    "learned for this session, but not saved: {}",
                    crate::files::chain(&e)
                ),
            });
            self.use_box(vid, pid, mapping);
        }
        ui.ctx().request_repaint_after(Duration::from_millis(50));
    }
}
