//! The robot's buses looked after: reconnecting a lost bus (torque off while stopped), and the health check
//! of every servo (answers, alarms, temperature, supply).

use super::*;

impl Robot {
    pub(super) fn ids_on(&self, i: usize) -> Vec<(u8, String)> {
        self.body
            .joints
            .iter()
            .filter(|j| self.body.bus_of(j) == i)
            .map(|j| (j.id, j.name.clone()))
            .collect()
    }

    /// Tries to open every lost bus; returns the names of the buses that came back. A bus that opens gets its
    /// servos pinged (the missing ones are warned about). While the robot is stopped its torque goes off: a
    /// reconnect never re-energises a stopped Kaspar. Otherwise it is woken where its servos stand
    /// ([`Robot::wake`]): their positions are read back before any goal, since a servo that lost its supply
    /// may have been moved by gravity or a hand.
    pub fn reconnect(&mut self) -> Vec<String> {
        let back = self.open_lost(true);
        for &i in &back {
            if self.latch.is_open()
                && let Err(e) = self.wake(i)
            {
                let name = &self.body.buses[i].name;
                self.warnings
                    .push(format!("waking bus {name} after it came back: {e}"));
            }
        }
        back.iter()
            .map(|&i| self.body.buses[i].name.clone())
            .collect()
    }

    /// Opens every lost bus and pings its servos; returns the indices of the buses opened. Nothing that moves
    /// is sent: with `stopped_torque_off`, a bus opened while the robot is stopped gets its torque off.
    pub(super) fn open_lost(&mut self, stopped_torque_off: bool) -> Vec<usize> {
        let mut back = Vec::new();
        for i in 0..self.slots.len() {
            if lock(&self.slots[i]).conn.is_some() {
                continue;
            }
            let cfg = self.body.buses[i].clone();
            let mut conn = match (self.opener)(&self.body, i, &cfg) {
                Ok(conn) => conn,
                Err(e) => {
                    lock(&self.slots[i]).lost = Some(e.to_string());
                    continue;
                }
            };
            let joints = self.ids_on(i);
            let mut failed = None;
            let mut silent = Vec::new();
            for (id, name) in &joints {
                match conn.ping(*id) {
                    Ok(true) => {}
                    Ok(false) | Err(BusError::NoAnswer(..)) => silent.push((*id, name.clone())),
                    Err(e) => {
                        failed = Some(e.to_string());
                        break;
                    }
                }
            }
            if failed.is_none() && !joints.is_empty() && silent.len() == joints.len() {
                // the port is there but nothing behind it: not back yet
                failed = Some(no_servo_answers(joints.len()));
            } else {
                for (id, name) in silent {
                    self.warnings
                        .push(format!("servo {id} ({name}) did not answer the ping"));
                }
            }
            let mut slot = lock(&self.slots[i]);
            if let Some(why) = failed {
                slot.lost = Some(why);
                continue;
            }
            let ids: Vec<u8> = joints.iter().map(|(id, _)| *id).collect();
            // under the bus's lock, as every write: a stop engaged meanwhile keeps the torque off
            if stopped_torque_off
                && !self.latch.is_open()
                && let Err(e) = conn.set_torque(&ids, false)
            {
                slot.lost = Some(e.to_string());
                continue;
            }
            slot.conn = Some(conn);
            slot.lost = None;
            slot.awake = false;
            back.push(i);
        }
        // where a servo of a bus that was away stands is known only when it is read back
        for &i in &back {
            for j in self.joints_on(i) {
                self.known[j] = false;
            }
        }
        back
    }

    /// The idle health check: asks every servo of every connected bus how it is. A bus on which no servo
    /// answers is lost: its adapter is unplugged or the servos' supply is off. Servos that stop or start
    /// answering, and new alarms, are reported once; an overload or overheating servo stops the robot
    /// (latched, with the reason). Returns the first bus lost.
    pub fn check(&mut self) -> Result<(), PartError> {
        let mut first = None;
        let mut health = Vec::new();
        for i in 0..self.slots.len() {
            if lock(&self.slots[i]).conn.is_none() {
                continue;
            }
            let joints = self.ids_on(i);
            let mut answered = 0;
            let mut silent = Vec::new();
            // servos that answered last time and now fall silent one after another, with none answering:
            // the supply or the adapter is gone, and waiting out every servo's timeout would only delay it
            let mut newly_silent_run = 0;
            for (id, _) in &joints {
                if answered == 0 && newly_silent_run >= 3 {
                    silent.push(*id);
                    continue;
                }
                let answer = {
                    let mut slot = lock(&self.slots[i]);
                    match slot.conn.as_mut() {
                        Some(conn) => conn.health(*id),
                        None => Err(BusError::port("not connected")),
                    }
                };
                match answer {
                    Ok(h) => {
                        answered += 1;
                        health.push((*id, h));
                    }
                    Err(BusError::NoAnswer(..) | BusError::UnknownServo(_)) => {
                        if !self.silent.contains(id) {
                            newly_silent_run += 1;
                        }
                        silent.push(*id);
                    }
                    Err(e) => {
                        let mut slot = lock(&self.slots[i]);
                        first.get_or_insert(self.lose(i, &mut slot, e.to_string()));
                        break;
                    }
                }
            }
            if first.is_some() {
                break;
            }
            if answered == 0 && !joints.is_empty() {
                let why = no_servo_answers(joints.len());
                let mut slot = lock(&self.slots[i]);
                first.get_or_insert(self.lose(i, &mut slot, why));
                break;
            }
            for (id, name) in &joints {
                let now_silent = silent.contains(id);
                let was_silent = self.silent.contains(id);
                if now_silent && !was_silent {
                    self.warnings
                        .push(format!("servo {id} ({name}) does not answer"));
                    self.silent.push(*id);
                } else if !now_silent && was_silent {
                    self.warnings
                        .push(format!("servo {id} ({name}) answers again"));
                    self.silent.retain(|s| s != id);
                }
            }
        }
        let mut stop_for = Vec::new();
        for (id, h) in &health {
            let name = self
                .body
                .joints
                .iter()
                .find(|j| j.id == *id)
                .map_or("?", |j| j.name.as_str());
            let before = self
                .health
                .iter()
                .find(|(i, _)| i == id)
                .map(|(_, h)| h.alarms.clone())
                .unwrap_or_default();
            for a in &h.alarms {
                if !before.contains(a) {
                    self.warnings
                        .push(format!("servo {id} ({name}) reports {}", a.describe()));
                }
            }
            for a in h.alarms.iter().filter(|a| a.stops()) {
                stop_for.push(format!("servo {id} ({name}) reports {}", a.describe()));
            }
        }
        if !health.is_empty() {
            self.health = health;
        }
        if !stop_for.is_empty() && self.latch.is_open() {
            let why = stop_for.join(", ");
            if let Err(e) = self.stopper.stop(StopCause::Fault(why)) {
                self.warnings
                    .push(format!("the stop after a servo alarm failed: {e}"));
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// The hottest servo and the lowest supply voltage of the last health check, where reported.
    pub fn health_summary(&self) -> Option<String> {
        let hottest = self
            .health
            .iter()
            .filter_map(|(_, h)| h.temperature_c)
            .fold(None, |m: Option<f64>, t| Some(m.map_or(t, |m| m.max(t))));
        let lowest = self
            .health
            .iter()
            .filter_map(|(_, h)| h.voltage_v)
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.min(v))));
        match (hottest, lowest) {
            (None, None) => None,
            (t, v) => Some(
                [
                    t.map(|t| format!("hottest servo {t:.0} °C")),
                    v.map(|v| format!("supply {v:.1} V")),
                ]
                .into_iter()
                .flatten()
                .collect::<Vec<_>>()
                .join(", "),
            ),
        }
    }
}
