//! The checks of a body: every value, every number within what its servo and a session need, and every id
//! one its bus's protocol gives a single servo. Each error comes with the path of the field it is about, so
//! that a file's error can say where.

use std::ops::RangeInclusive;

use super::{BodyConfig, BodyError, MAX_HOLD_S, MAX_SPEED_DEG_S, Protocol, ServoModel};
use crate::bounds::{FieldPath, Range, show};

/// The longest name of a bus, joint, pose or gesture.
pub const MAX_NAME_BYTES: usize = 64;

/// A bus's baud rate: what the serial adapters and every protocol here can do (as `--baud`).
pub const BAUD: Range = Range::whole(1200.0, 4_500_000.0, "baud");
/// A gesture's hold of one pose.
pub const HOLD_S: Range = Range::new(0.0, MAX_HOLD_S, "s");
/// A gesture's time to reach one of its poses.
pub const MOVE_S: Range = Range::new(0.0, MAX_HOLD_S, "s");
/// The slowest speed limit: slower, a joint's move across its range would take minutes (and at 0, for ever).
pub const MIN_SPEED_DEG_S: f64 = 1.0;

impl Protocol {
    /// The ids a single servo (or a Maestro's channel) can have on this bus. Dynamixel Protocol 1.0 and
    /// HerkuleX: 0 to 253 (254 is the broadcast id, 255 begins a packet); Protocol 2.0: 0 to 252 (253 and
    /// 255 are reserved, 254 is the broadcast id); a Mini Maestro: channels 0 to 23.
    pub fn servo_ids(self) -> RangeInclusive<u8> {
        match self {
            Protocol::Dynamixel1 | Protocol::Herkulex => 0..=253,
            Protocol::Dynamixel2 => 0..=252,
            Protocol::Maestro => 0..=23,
        }
    }

    /// What an id outside [`Protocol::servo_ids`] is to this protocol.
    fn what_id(self, id: u8) -> &'static str {
        match (self, id) {
            (Protocol::Maestro, _) => "a channel no Mini Maestro has",
            (_, 254) => "the broadcast id (goals and torque sent to it reach every servo)",
            (Protocol::Dynamixel2, 253) => "reserved (0xFD is part of the packet's header)",
            _ => "reserved (0xFF is the packet's header)",
        }
    }
}

impl ServoModel {
    /// The degrees the servo can reach, from its raw range (rounded inwards to a tenth of a degree).
    pub fn reach(self) -> Range {
        let (lo, hi) = self.raw_limits();
        let deg = |raw: i32| self.raw_to_degrees(raw) * 10.0;
        Range::new(
            (deg(lo) - 1e-6).ceil() / 10.0,
            (deg(hi) + 1e-6).floor() / 10.0,
            "degrees",
        )
    }

    /// The fastest speed limit a body may give it: what its speed register can ask for (an AX-12's 1023
    /// units of 0.111 rpm, an MX-28's of 0.114 rpm), and at most [`MAX_SPEED_DEG_S`].
    pub fn max_speed_deg_s(self) -> f64 {
        match self {
            ServoModel::Ax12 => 681.0,
            ServoModel::Mx28 => 699.0,
            ServoModel::Xm430 | ServoModel::Drs0101 | ServoModel::Rc => MAX_SPEED_DEG_S,
        }
    }

    /// The range of its joints' speed limits.
    pub fn speed_range(self) -> Range {
        Range::new(MIN_SPEED_DEG_S, self.max_speed_deg_s(), "deg/s")
    }
}

/// A refused body: the error, and the path of the field it is about (when it is about one).
pub(super) type Refused = Box<(BodyError, Option<FieldPath>)>;

fn invalid(message: String, at: FieldPath) -> Result<(), Refused> {
    Err(Box::new((BodyError::Invalid(message), Some(at))))
}

fn bounded(
    range: &Range,
    owner: String,
    field: &str,
    v: f64,
    at: FieldPath,
) -> Result<(), Refused> {
    match range.check(field, v) {
        Ok(_) => Ok(()),
        Err(error) => Err(Box::new((BodyError::Range { owner, error }, Some(at)))),
    }
}

fn root() -> FieldPath {
    FieldPath::root()
}

impl BodyConfig {
    pub(super) fn check(&self) -> Result<(), Refused> {
        if self.buses.is_empty() {
            return invalid(
                "a body needs at least one bus".into(),
                root().field("buses"),
            );
        }
        // names go into every recording's lines (a taught pose names its joints): short enough that a line
        // always fits what the reader takes
        let names = self
            .buses
            .iter()
            .map(|b| ("bus", &b.name))
            .chain(self.joints.iter().map(|j| ("joint", &j.name)))
            .chain(self.poses.keys().map(|p| ("pose", p)))
            .chain(self.gestures.keys().map(|g| ("gesture", g)));
        for (what, name) in names {
            if name.is_empty() || name.len() > MAX_NAME_BYTES {
                return invalid(
                    format!(
                        "a {what} name is 1 to {MAX_NAME_BYTES} bytes: {:?} has {}",
                        crate::files::excerpt(name, 40),
                        name.len()
                    ),
                    root(),
                );
            }
        }
        for (i, b) in self.buses.iter().enumerate() {
            let at = root().field("buses").index(i).field("baud");
            bounded(&BAUD, format!("bus {}", b.name), "baud", b.baud.into(), at)?;
        }
        for (i, j) in self.joints.iter().enumerate() {
            self.check_joint(i)?;
            let at = |field: &str| root().field("joints").index(i).field(field);
            if self.joints[..i].iter().any(|a| a.name == j.name) {
                return invalid(format!("joint name {} appears twice", j.name), at("name"));
            }
            if let Some(a) = self.joints[..i]
                .iter()
                .find(|a| a.id == j.id && self.bus_of(a) == self.bus_of(j))
            {
                return invalid(
                    format!(
                        "joints {} and {} share id {} on one bus",
                        a.name, j.name, j.id
                    ),
                    at("id"),
                );
            }
        }
        for (name, pose) in &self.poses {
            for (joint, deg) in pose {
                let at = root().field("poses").key(name).key(joint);
                let Some(j) = self.joint_index(joint).map(|i| &self.joints[i]) else {
                    return invalid(format!("pose {name} names an unknown joint {joint}"), at);
                };
                bounded(
                    &j.model.reach(),
                    format!("pose {name}"),
                    joint,
                    *deg,
                    at.clone(),
                )?;
                // a pose's target is within its joint's own limits: refused here, never clamped in a session
                let limits = Range::new(j.min_deg, j.max_deg, "deg");
                let within = format!("{joint} (within the joint's min_deg and max_deg)");
                bounded(&limits, format!("pose {name}"), &within, *deg, at)?;
            }
        }
        for (name, steps) in &self.gestures {
            for (i, s) in steps.iter().enumerate() {
                let at = |field: &str| root().field("gestures").key(name).index(i).field(field);
                if !self.poses.contains_key(&s.pose) {
                    return invalid(
                        format!("gesture {name} names an unknown pose {}", s.pose),
                        at("pose"),
                    );
                }
                let field = format!("hold_s of step {} (pose {})", i + 1, s.pose);
                bounded(
                    &HOLD_S,
                    format!("gesture {name}"),
                    &field,
                    s.hold_s,
                    at("hold_s"),
                )?;
                if let Some(m) = s.move_s {
                    let field = format!("move_s of step {} (pose {})", i + 1, s.pose);
                    bounded(&MOVE_S, format!("gesture {name}"), &field, m, at("move_s"))?;
                }
            }
        }
        let arm = self.pointing_arm.iter().enumerate();
        let arm = arm.map(|(i, j)| (j, root().field("pointing_arm").index(i)));
        for (j, at) in arm.chain(self.mouth.iter().map(|j| (j, root().field("mouth")))) {
            if self.joint_index(j).is_none() {
                return invalid(format!("unknown joint {j}"), at);
            }
        }
        Ok(())
    }

    fn check_joint(&self, i: usize) -> Result<(), Refused> {
        let j = &self.joints[i];
        let at = |field: &str| root().field("joints").index(i).field(field);
        if let Some(b) = &j.bus
            && !self.buses.iter().any(|x| &x.name == b)
        {
            return invalid(
                format!("joint {} names an unknown bus {b}", j.name),
                at("bus"),
            );
        }
        let protocol = self.buses[self.bus_of(j)].protocol;
        if !j.model.protocol_ok(protocol) {
            return invalid(
                format!(
                    "joint {}: a {:?} servo cannot be on a {protocol:?} bus",
                    j.name, j.model
                ),
                at("model"),
            );
        }
        let ids = protocol.servo_ids();
        if !ids.contains(&j.id) {
            let e = BodyError::ReservedId {
                joint: j.name.clone(),
                id: j.id,
                protocol,
                what: protocol.what_id(j.id),
                ids,
            };
            return Err(Box::new((e, Some(at("id")))));
        }
        let owner = || format!("joint {}", j.name);
        let reach = j.model.reach();
        for (what, v) in [
            ("min_deg", j.min_deg),
            ("max_deg", j.max_deg),
            ("rest_deg", j.rest_deg),
        ] {
            if v.is_finite() && !v.is_subnormal() && !reach.contains(v) {
                return invalid(
                    format!(
                        "joint {}: {what} is {} degrees, beyond what the servo can reach ({} to {})",
                        j.name,
                        show(v),
                        reach.min,
                        reach.max
                    ),
                    at(what),
                );
            }
            bounded(&reach, owner(), what, v, at(what))?;
        }
        if j.min_deg >= j.max_deg {
            return invalid(
                format!("joint {}: min_deg must be below max_deg", j.name),
                at("max_deg"),
            );
        }
        if !(j.min_deg..=j.max_deg).contains(&j.rest_deg) {
            return invalid(
                format!("joint {}: rest_deg is outside its range", j.name),
                at("rest_deg"),
            );
        }
        bounded(
            &j.model.speed_range(),
            owner(),
            "speed_limit_deg_s",
            j.speed_limit_deg_s,
            at("speed_limit_deg_s"),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_joint(protocol: &str, model: &str, id: u32) -> String {
        format!(
            "(name: \"K\", buses: [(name: \"b\", protocol: {protocol}, port: \"/dev/null\", baud: 115200)],\n\
             joints: [(name: \"NECK\", id: {id}, model: {model}, min_deg: -10.0, max_deg: 10.0, rest_deg: 0.0,\n\
             speed_limit_deg_s: 30.0)], poses: {{}}, stop: TorqueOff)"
        )
    }

    /// A joint at an id that addresses every servo (or none) is refused, naming the joint: its goals and
    /// torque would reach every servo on the bus.
    #[test]
    fn broadcast_and_reserved_ids_are_refused_naming_the_joint() {
        for (protocol, model, refused, last) in [
            ("Dynamixel1", "AX12", &[254, 255][..], 253),
            ("Dynamixel1", "MX28", &[254, 255], 253),
            ("Dynamixel2", "XM430", &[253, 254, 255], 252),
            ("Herkulex", "DRS0101", &[254, 255], 253),
            ("Maestro", "RC", &[24, 127, 254], 23),
        ] {
            for &id in refused {
                let e = BodyConfig::from_ron(&one_joint(protocol, model, id)).unwrap_err();
                assert!(
                    matches!(&e, BodyError::ReservedId { joint, id: i, .. } if joint == "NECK" && u32::from(*i) == id),
                    "{protocol} {id}: {e}"
                );
                let m = e.to_string();
                assert!(m.starts_with(&format!("joint NECK: id {id} is ")), "{m}");
                assert!(m.ends_with(&format!("from 0 to {last}")), "{m}");
                if id == 254 && protocol != "Maestro" {
                    assert!(m.contains("broadcast"), "{m}");
                }
            }
            for id in [0, 1, last] {
                BodyConfig::from_ron(&one_joint(protocol, model, id))
                    .unwrap_or_else(|e| panic!("{protocol} id {id}: {e}"));
            }
        }
    }

    /// In a file, the refused id says its line and column.
    #[test]
    fn a_refused_id_says_where_it_is() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b.ron");
        std::fs::write(&path, one_joint("Dynamixel2", "XM430", 253)).unwrap();
        let e = crate::files::chain(&BodyConfig::load(&path).unwrap_err());
        assert!(
            e.starts_with(&format!(
                "in body {}:2:29: joint NECK: id 253 is reserved",
                path.display()
            )),
            "{e}"
        );
    }

    #[test]
    fn every_number_is_bounded_on_both_sides() {
        type Set = fn(&mut BodyConfig, f64);
        let fields: [(&str, Set, bool); 6] = [
            ("min_deg", |b, v| b.joints[3].min_deg = v, true),
            ("max_deg", |b, v| b.joints[3].max_deg = v, false),
            ("rest_deg", |b, v| b.joints[3].rest_deg = v, true),
            (
                "speed_limit_deg_s",
                |b, v| b.joints[3].speed_limit_deg_s = v,
                false,
            ),
            (
                "TORSO",
                |b, v| {
                    b.poses.get_mut("rest").unwrap().insert("TORSO".into(), v);
                },
                true,
            ),
            (
                "hold_s",
                |b, v| b.gestures.get_mut("nod").unwrap()[1].hold_s = v,
                true,
            ),
        ];
        for (name, set, zero_ok) in fields {
            for bad in [1e-320, 1e308, 2f64.powi(64), f64::NAN, f64::INFINITY, -1e6] {
                let mut b = BodyConfig::kaspar_1c().unwrap();
                set(&mut b, bad);
                let e = b.validate().unwrap_err().to_string();
                assert!(e.contains(name), "{name} = {bad}: {e}");
            }
            let mut b = BodyConfig::kaspar_1c().unwrap();
            set(&mut b, -0.0);
            assert_eq!(b.validate().is_ok(), zero_ok, "{name} = -0");
        }
        let mut b = BodyConfig::kaspar_1c().unwrap();
        b.joints[0].speed_limit_deg_s = 681.0;
        b.validate().unwrap();
        b.joints[0].speed_limit_deg_s = 682.0;
        let e = b.validate().unwrap_err().to_string();
        assert_eq!(
            e,
            "joint EYES_LR: speed_limit_deg_s must be a finite number from 1 to 681 deg/s, got 682"
        );
        b.joints[0].speed_limit_deg_s = 0.5;
        assert!(b.validate().is_err(), "below 1 deg/s");
        let mut b = BodyConfig::kaspar_3().unwrap();
        b.joints[20].speed_limit_deg_s = 1000.0;
        b.validate().unwrap();
        for baud in [0, 300, 5_000_000] {
            let mut b = BodyConfig::kaspar_3().unwrap();
            b.buses[1].baud = baud;
            let e = b.validate().unwrap_err().to_string();
            assert!(e.starts_with("bus eyes: baud must be"), "{e}");
        }
    }

    #[test]
    fn each_model_s_reach() {
        let r = |m: ServoModel| (m.reach().min, m.reach().max);
        assert_eq!(r(ServoModel::Ax12), (-150.1, 149.8));
        assert_eq!(r(ServoModel::Xm430), (-180.0, 179.9));
        assert_eq!(r(ServoModel::Drs0101), (-166.4, 166.0));
        assert_eq!(r(ServoModel::Rc), (-100.0, 100.0));
    }
}
