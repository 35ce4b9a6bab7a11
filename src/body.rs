//! A body as configuration: its buses, its joints (servo id, model, safe range, rest position, speed limit),
//! its named poses and its gestures (keyframes, `keyframes.rs`), and their saving (`save.rs`). Plain data
//! and its checks, no hardware: the session names it, the robot drives it. Nothing about one Kaspar is
//! hard-coded: later versions are new files.
//!
//! Joint positions are degrees from the servo's centre; speeds are degrees per second. Each servo model's
//! table below turns them into the bus's raw units.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::bounds::{OutOfRange, Place, spans};

mod check;
pub use check::MAX_NAME_BYTES;
pub mod keyframes;
pub mod save;
mod unique;

/// A serial bus protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Protocol {
    /// Dynamixel Protocol 1.0 (AX-12, MX in v1 mode).
    Dynamixel1,
    /// Dynamixel Protocol 2.0 (X series).
    Dynamixel2,
    /// Dongbu HerkuleX DRS-0101/0201.
    Herkulex,
    /// Pololu Maestro compact protocol (RC servos).
    Maestro,
}

/// A servo model: how degrees map to the bus's units, and (for Dynamixel) where its registers are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ServoModel {
    /// Dynamixel AX-12(A/+/W): 1024 steps over 300 degrees, Protocol 1.0.
    #[serde(rename = "AX12")]
    Ax12,
    /// Dynamixel MX-28 in Protocol 1.0: 4096 steps over 360 degrees.
    #[serde(rename = "MX28")]
    Mx28,
    /// Dynamixel X series (XL430, XM430) in Protocol 2.0: 4096 steps over 360 degrees.
    #[serde(rename = "XM430")]
    Xm430,
    /// HerkuleX DRS-0101/0201: 1024 steps of 0.325 degrees.
    #[serde(rename = "DRS0101")]
    Drs0101,
    /// A hobby RC servo on a Maestro (e.g. Hitec HS-82MG): quarter-microseconds, 1500 us at the centre.
    #[serde(rename = "RC")]
    Rc,
}

/// Where a Dynamixel model keeps what we use: (address, length in bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DxlRegisters {
    pub torque_enable: (u8, u8),
    pub goal_position: (u8, u8),
    pub moving_speed: (u8, u8),
    pub present_position: (u8, u8),
    /// Present input voltage (0.1 V units), then present temperature (degrees C), adjacent on every model.
    pub voltage_temperature: (u8, u8),
    /// The X series' hardware error status (its alarms; Protocol 1.0 servos put them in every status).
    pub hardware_error: Option<u8>,
}

impl ServoModel {
    /// Raw units per degree.
    pub fn steps_per_degree(self) -> f64 {
        match self {
            ServoModel::Ax12 => 1023.0 / 300.0,
            ServoModel::Mx28 | ServoModel::Xm430 => 4096.0 / 360.0,
            ServoModel::Drs0101 => 1.0 / 0.325,
            // 10 us per degree, in quarter-microseconds
            ServoModel::Rc => 40.0,
        }
    }

    /// The raw value of 0 degrees.
    pub fn centre_raw(self) -> i32 {
        match self {
            ServoModel::Ax12 | ServoModel::Drs0101 => 512,
            ServoModel::Mx28 | ServoModel::Xm430 => 2048,
            ServoModel::Rc => 6000,
        }
    }

    /// The raw range the servo accepts.
    pub fn raw_limits(self) -> (i32, i32) {
        match self {
            ServoModel::Ax12 | ServoModel::Drs0101 => (0, 1023),
            ServoModel::Mx28 | ServoModel::Xm430 => (0, 4095),
            // 500..2500 us
            ServoModel::Rc => (2000, 10000),
        }
    }

    /// Degrees per second of one raw speed unit, and the largest raw speed.
    pub fn speed_unit(self) -> (f64, u32) {
        match self {
            // 0.111 rpm
            ServoModel::Ax12 => (0.111 * 6.0, 1023),
            // 0.114 rpm
            ServoModel::Mx28 => (0.114 * 6.0, 1023),
            // profile velocity, 0.229 rpm
            ServoModel::Xm430 => (0.229 * 6.0, 32767),
            // HerkuleX moves by play time, not speed: the bus converts
            ServoModel::Drs0101 => (1.0, u32::MAX),
            // Maestro speed: 0.25 us per 10 ms = 2.5 degrees per second at 10 us per degree
            ServoModel::Rc => (2.5, 3000),
        }
    }

    pub fn protocol_ok(self, p: Protocol) -> bool {
        matches!(
            (self, p),
            (ServoModel::Ax12 | ServoModel::Mx28, Protocol::Dynamixel1)
                | (ServoModel::Xm430, Protocol::Dynamixel2)
                | (ServoModel::Drs0101, Protocol::Herkulex)
                | (ServoModel::Rc, Protocol::Maestro)
        )
    }

    /// The Dynamixel control table entries (None for other families).
    pub fn dxl_registers(self) -> Option<DxlRegisters> {
        match self {
            ServoModel::Ax12 | ServoModel::Mx28 => Some(DxlRegisters {
                torque_enable: (24, 1),
                goal_position: (30, 2),
                moving_speed: (32, 2),
                present_position: (36, 2),
                voltage_temperature: (42, 2),
                hardware_error: None,
            }),
            ServoModel::Xm430 => Some(DxlRegisters {
                torque_enable: (64, 1),
                goal_position: (116, 4),
                moving_speed: (112, 4),
                present_position: (132, 4),
                voltage_temperature: (144, 3),
                hardware_error: Some(70),
            }),
            _ => None,
        }
    }

    pub fn degrees_to_raw(self, degrees: f64) -> i32 {
        let (lo, hi) = self.raw_limits();
        ((self.centre_raw() as f64 + degrees * self.steps_per_degree()).round() as i32)
            .clamp(lo, hi)
    }

    pub fn raw_to_degrees(self, raw: i32) -> f64 {
        (raw - self.centre_raw()) as f64 / self.steps_per_degree()
    }

    /// The raw speed for a speed in degrees per second (at least 1: 0 means "as fast as possible" on
    /// Dynamixel and Maestro, which a speed limit must never ask for).
    pub fn speed_to_raw(self, deg_per_s: f64) -> u32 {
        let (unit, max) = self.speed_unit();
        ((deg_per_s / unit).floor() as u32).clamp(1, max)
    }
}

/// One serial bus of the body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// A short name ("body", "eyes"); joints name their bus by it.
    pub name: String,
    pub protocol: Protocol,
    /// The serial port, e.g. /dev/ttyUSB0 (the command line may override it).
    pub port: String,
    pub baud: u32,
}

/// One joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    pub name: String,
    /// The bus it is on (by name); the first bus when left out.
    #[serde(default)]
    pub bus: Option<String>,
    pub id: u8,
    pub model: ServoModel,
    /// The safe range in degrees: no command ever leaves it.
    pub min_deg: f64,
    pub max_deg: f64,
    pub rest_deg: f64,
    /// The fastest this joint may move, degrees per second.
    pub speed_limit_deg_s: f64,
}

/// A named pose: target degrees for some joints.
pub type Pose = BTreeMap<String, f64>;

/// One step of a gesture (a keyframe): a pose, how long the move to it should take, and how long to hold it
/// before the next step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GestureStep {
    pub pose: String,
    /// The time to reach the pose, seconds; left out: at each joint's speed limit. A move that would need a
    /// joint faster than its limit takes longer: it is played at the limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub move_s: Option<f64>,
    pub hold_s: f64,
}

/// What the stop button does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopMode {
    /// Torque off on every servo: the robot goes limp.
    TorqueOff,
    /// Go to the rest pose at each joint's speed limit and hold it.
    HoldRest,
}

/// A body file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyConfig {
    pub name: String,
    pub buses: Vec<BusConfig>,
    pub joints: Vec<JointConfig>,
    #[serde(deserialize_with = "unique::poses")]
    pub poses: BTreeMap<String, Pose>,
    #[serde(default, deserialize_with = "unique::gestures")]
    pub gestures: BTreeMap<String, Vec<GestureStep>>,
    pub stop: StopMode,
    /// The joints whose torque goes off while the children show Kaspar where to point (step 2).
    #[serde(default)]
    pub pointing_arm: Vec<String>,
    /// The joint that opens the mouth (lip-sync).
    #[serde(default)]
    pub mouth: Option<String>,
}

/// The longest a gesture may hold one of its poses.
pub const MAX_HOLD_S: f64 = 60.0;
/// The fastest speed limit a body file may give a joint (an AX-12 turns at most about 684 deg/s unloaded).
pub const MAX_SPEED_DEG_S: f64 = 1000.0;

pub const KASPAR_1C_RON: &str = include_str!("../assets/robots/kaspar-1c.ron");
pub const KASPAR_3_RON: &str = include_str!("../assets/robots/kaspar-3.ron");

/// What is wrong with a body file, or with a body for the game it is to play.
#[derive(Debug, thiserror::Error)]
pub enum BodyError {
    #[error("reading body {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An error in a file: `place` says where (a line and column, or the field of a number ron refused).
    #[error("in body {}{place}", path.display())]
    In {
        path: PathBuf,
        place: Place,
        #[source]
        source: Box<BodyError>,
    },
    #[error("the built-in assets/robots/{0}")]
    Builtin(&'static str, #[source] Box<BodyError>),
    /// A syntax error, with its line and column.
    #[error("{0}")]
    Syntax(ron::error::SpannedError),
    #[error("writing the body as RON: {0}")]
    Write(ron::Error),
    /// The body contradicts itself (a joint's range, a pose's unknown joint, ...).
    #[error("{0}")]
    Invalid(String),
    /// The body lacks what the game will use (a pointing pose, a reaction gesture).
    #[error("{0}")]
    Unfit(String),
    /// A number outside its range, in a joint, a bus, a pose or a gesture (`owner`).
    #[error("{owner}: {error}")]
    Range { owner: String, error: OutOfRange },
    /// A joint at an id its bus's protocol keeps for itself (a broadcast id reaches every servo) or does not
    /// have.
    #[error(
        "joint {joint}: id {id} is {what} on a {protocol:?} bus; a servo there takes an id from {} to {}",
        ids.start(),
        ids.end()
    )]
    ReservedId {
        joint: String,
        id: u8,
        protocol: Protocol,
        what: &'static str,
        ids: std::ops::RangeInclusive<u8>,
    },
}

impl BodyConfig {
    pub fn from_ron(text: &str) -> Result<Self, BodyError> {
        Self::parse(text).map_err(|r| r.0)
    }

    /// Reads and checks a body; an error comes with its place in `text`.
    fn parse(text: &str) -> Result<Self, Box<(BodyError, Place)>> {
        let body: BodyConfig = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
            .from_str(text)
            .map_err(|e| {
                let place = spans::syntax_place(text, &e);
                Box::new((BodyError::Syntax(e), place))
            })?;
        body.check().map_err(|r| {
            let (e, at) = *r;
            Box::new((e, spans::value_place(text, at.as_ref())))
        })?;
        Ok(body)
    }

    pub fn load(path: &Path) -> Result<Self, BodyError> {
        let text = crate::files::read_text(path).map_err(|source| BodyError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text).map_err(|r| {
            let (e, place) = *r;
            BodyError::In {
                path: path.to_path_buf(),
                place,
                source: Box::new(e),
            }
        })
    }

    /// The shipped Kaspar 1C (17 Dynamixel AX-12 on Protocol 1.0).
    pub fn kaspar_1c() -> Result<Self, BodyError> {
        Self::from_ron(KASPAR_1C_RON).map_err(|e| BodyError::Builtin("kaspar-1c.ron", Box::new(e)))
    }

    pub fn kaspar_3() -> Result<Self, BodyError> {
        Self::from_ron(KASPAR_3_RON).map_err(|e| BodyError::Builtin("kaspar-3.ron", Box::new(e)))
    }

    /// The body as RON (for saving taught poses back; the comments of a hand-written file are not kept).
    pub fn to_ron(&self) -> Result<String, BodyError> {
        let pretty = ron::ser::PrettyConfig::default().struct_names(false);
        ron::ser::to_string_pretty(self, pretty).map_err(BodyError::Write)
    }

    /// Takes taught pointing poses, in the order they were taught: (location from 1, joint angles); the last
    /// one of each location wins. Returns how many locations were updated.
    pub fn take_taught_poses<'a>(
        &mut self,
        taught: impl IntoIterator<Item = (u32, &'a [(String, f64)])>,
    ) -> usize {
        let mut updated = std::collections::BTreeSet::new();
        for (location, joints) in taught {
            let name = Self::point_pose_name(location.saturating_sub(1) as usize);
            let pose = self.poses.entry(name).or_default();
            for (joint, deg) in joints {
                pose.insert(joint.clone(), *deg);
            }
            updated.insert(location);
        }
        updated.len()
    }

    /// The index of a joint's bus.
    pub fn bus_of(&self, joint: &JointConfig) -> usize {
        joint
            .bus
            .as_ref()
            .and_then(|b| self.buses.iter().position(|x| &x.name == b))
            .unwrap_or(0)
    }

    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The pointing pose of a location (0-based): `point_<n>` with n from 1.
    pub fn point_pose_name(location: usize) -> String {
        format!("point_{}", location + 1)
    }

    /// Checks the body against the game it will play: a pointing pose for every location, and the reaction
    /// gestures the protocol names. A body without `point_2` used to be taken for a lost bus and retried for
    /// ever; a missing gesture did nothing without a word.
    pub fn check_against(&self, config: &crate::config::Config) -> Result<(), BodyError> {
        let missing: Vec<String> = (0..config.locations)
            .map(Self::point_pose_name)
            .filter(|p| !self.poses.contains_key(p))
            .collect();
        if !missing.is_empty() {
            return Err(BodyError::Unfit(format!(
                "body {} has no pose {} for the game's {} locations",
                self.name,
                missing.join(", "),
                config.locations
            )));
        }
        for (what, g) in [
            ("green_gesture", &config.protocol.green_gesture),
            ("red_gesture", &config.protocol.red_gesture),
        ] {
            if !g.is_empty() && !self.gestures.contains_key(g) {
                return Err(BodyError::Unfit(format!(
                    "the configuration's protocol.{what} is {g:?}, which body {} does not have (it has {})",
                    self.name,
                    self.gestures.keys().cloned().collect::<Vec<_>>().join(", ")
                )));
            }
        }
        Ok(())
    }

    /// Checks every value and every number's range (finite, within what the servo and a session need);
    /// the error names the joint, pose or gesture.
    pub fn validate(&self) -> Result<(), BodyError> {
        self.check().map_err(|r| r.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_say_what_kind_and_where() {
        let mut b = BodyConfig::kaspar_1c().unwrap();
        b.joints[0].rest_deg = 1e3;
        assert!(matches!(b.validate(), Err(BodyError::Invalid(m)) if m.contains("rest_deg")));
        let mut b = BodyConfig::kaspar_1c().unwrap();
        b.poses.remove("point_2");
        let e = b.check_against(&crate::config::Config::default());
        assert!(matches!(e, Err(BodyError::Unfit(m)) if m.contains("point_2")));
        assert!(matches!(
            BodyConfig::from_ron("(name: 3)"),
            Err(BodyError::Syntax(_))
        ));
        let e = BodyConfig::load(Path::new("/no/such/body.ron")).unwrap_err();
        assert!(matches!(e, BodyError::Read { .. }));
    }

    #[test]
    fn shipped_bodies_load() {
        let k1 = BodyConfig::kaspar_1c().unwrap();
        assert_eq!(k1.joints.len(), 17);
        assert!(k1.joints.iter().all(|j| j.model == ServoModel::Ax12));
        assert_eq!(k1.buses[0].protocol, Protocol::Dynamixel1);
        assert_eq!(k1.buses[0].baud, 115200);
        assert_eq!(k1.joints[0].name, "EYES_LR");
        assert_eq!(k1.joints[16].id, 17);
        for l in 0..3 {
            assert!(k1.poses.contains_key(&BodyConfig::point_pose_name(l)));
        }
        let k3 = BodyConfig::kaspar_3().unwrap();
        assert_eq!(
            k3.joints
                .iter()
                .filter(|j| j.model == ServoModel::Drs0101)
                .count(),
            16
        );
        assert_eq!(
            k3.joints
                .iter()
                .filter(|j| j.model == ServoModel::Rc)
                .count(),
            6
        );
        assert_eq!(k3.buses.len(), 2);
    }

    #[test]
    fn unit_conversions() {
        assert_eq!(ServoModel::Ax12.degrees_to_raw(0.0), 512);
        assert_eq!(ServoModel::Ax12.degrees_to_raw(150.0), 1023);
        assert_eq!(ServoModel::Xm430.degrees_to_raw(90.0), 3072);
        assert_eq!(ServoModel::Rc.degrees_to_raw(0.0), 6000);
        assert_eq!(ServoModel::Drs0101.degrees_to_raw(10.0), 543);
        assert!((ServoModel::Ax12.raw_to_degrees(512 + 341) - 100.0).abs() < 0.2);
        assert_eq!(
            ServoModel::Ax12.speed_to_raw(0.0),
            1,
            "never 0: that means full speed"
        );
        assert_eq!(ServoModel::Ax12.speed_to_raw(66.7), 100);
    }

    #[test]
    fn a_body_survives_saving() {
        let b = BodyConfig::kaspar_3().unwrap();
        assert_eq!(BodyConfig::from_ron(&b.to_ron().unwrap()).unwrap(), b);
    }

    #[test]
    fn bad_bodies_are_refused() {
        let mut b = BodyConfig::kaspar_1c().unwrap();
        b.joints[3].min_deg = 10.0;
        b.joints[3].rest_deg = 0.0;
        assert!(b.validate().unwrap_err().to_string().contains("rest_deg"));
        let mut b = BodyConfig::kaspar_1c().unwrap();
        b.joints[1].id = b.joints[0].id;
        assert!(b.validate().unwrap_err().to_string().contains("share id"));
        let mut b = BodyConfig::kaspar_1c().unwrap();
        b.joints[0].max_deg = 400.0;
        assert!(b.validate().unwrap_err().to_string().contains("beyond"));
    }

    #[test]
    fn a_body_must_have_what_the_game_uses() {
        let cfg = crate::config::Config::default();
        let b = BodyConfig::kaspar_1c().unwrap();
        b.check_against(&cfg).unwrap();
        let mut no_point = b.clone();
        no_point.poses.remove("point_2");
        let e = no_point.check_against(&cfg).unwrap_err().to_string();
        assert!(e.contains("point_2"), "{e}");
        let mut cfg2 = cfg.clone();
        cfg2.protocol.red_gesture = "frown".into();
        let e = b.check_against(&cfg2).unwrap_err().to_string();
        assert!(e.contains("red_gesture") && e.contains("frown"), "{e}");
    }

    /// A body value that is not a finite, sane number is refused at load, never met on the live path
    /// (`hold_s: inf` used to pass and panic the session at the first green).
    #[test]
    fn non_finite_and_absurd_body_numbers_are_refused() {
        let text = KASPAR_1C_RON.replacen("hold_s: 1.0", "hold_s: inf", 1);
        let e = BodyConfig::from_ron(&text).unwrap_err().to_string();
        assert!(e.contains("hold_s") && e.contains("inf"), "{e}");
        for bad in [-1.0, 61.0, f64::NAN] {
            let mut b = BodyConfig::kaspar_1c().unwrap();
            b.gestures.get_mut("happy").unwrap()[0].hold_s = bad;
            assert!(
                b.validate().unwrap_err().to_string().contains("hold_s"),
                "{bad}"
            );
        }
        for bad in [f64::INFINITY, f64::NAN, 0.0, -5.0, 5000.0] {
            let mut b = BodyConfig::kaspar_1c().unwrap();
            b.joints[4].speed_limit_deg_s = bad;
            assert!(
                b.validate()
                    .unwrap_err()
                    .to_string()
                    .contains("speed_limit"),
                "{bad}"
            );
        }
        let mut b = BodyConfig::kaspar_1c().unwrap();
        b.poses
            .get_mut("rest")
            .unwrap()
            .insert("TORSO".into(), f64::NAN);
        assert!(b.validate().unwrap_err().to_string().contains("finite"));
        let mut b = BodyConfig::kaspar_1c().unwrap();
        b.joints[2].rest_deg = f64::NAN;
        assert!(b.validate().is_err());
    }
}
