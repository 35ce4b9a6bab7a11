//! The robot side of a run, set up in one place: which body (`RobotChoice`), its options, and the body a
//! session drives with the simulator behind it, the stop path and what the window may show of it.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::config::Config;
use crate::robot::body::{BodyConfig, Protocol};
use crate::robot::sim::SimKaspar;
use crate::robot::{Robot, RobotBody, StopHandle, serial_opener};
use crate::run::RunError;
use crate::session::parts::{Body, TimingOnlyBody};
use crate::stop::StopLatch;
use crate::view::BodyView;

/// Which body a run drives: the simulated Kaspar (the default), a real bus of one protocol (the body's
/// first bus, on `RobotOptions::port`), or no servos at all (a `TimingOnlyBody`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RobotChoice {
    #[default]
    Sim,
    Dynamixel1,
    Dynamixel2,
    Herkulex,
    None,
}

impl RobotChoice {
    /// The protocol of the first bus a real robot's choice names (none: the simulated or no robot).
    pub fn protocol(self) -> Option<Protocol> {
        match self {
            RobotChoice::Dynamixel1 => Some(Protocol::Dynamixel1),
            RobotChoice::Dynamixel2 => Some(Protocol::Dynamixel2),
            RobotChoice::Herkulex => Some(Protocol::Herkulex),
            RobotChoice::Sim | RobotChoice::None => None,
        }
    }
}

/// The robot side of a run.
#[derive(Debug, Clone, Default)]
pub struct RobotOptions {
    pub choice: RobotChoice,
    /// The body file (default: the built-in Kaspar 1C).
    pub body: Option<PathBuf>,
    /// The first bus's port; further buses use `<port>-<bus name>`.
    pub port: Option<String>,
    pub baud: Option<u32>,
}

/// A body for a session, the simulator behind it when there is one (kept alive as long as the body), and the
/// stop path that reaches its servos without the session.
pub struct RobotSetup {
    pub body: Box<dyn Body>,
    pub sim: Option<SimKaspar>,
    pub stop: StopHandle,
    /// Why a bus could not be opened at the start, if one could not.
    pub unreachable: Option<String>,
    /// What the window shows of the body (its gestures, how it stops).
    pub view: BodyView,
}

/// Builds the body a run drives.
pub fn build_body(config: &Config, opts: &RobotOptions) -> Result<RobotSetup, RunError> {
    let latch = Arc::new(StopLatch::new());
    if opts.choice == RobotChoice::None {
        // the gestures a key map or the window may name, from the body file or the built-in Kaspar 1C
        let named = match &opts.body {
            Some(path) => BodyConfig::load(path).ok(),
            None => BodyConfig::kaspar_1c().ok(),
        };
        return Ok(RobotSetup {
            body: Box::new(TimingOnlyBody::new(config)),
            sim: None,
            stop: StopHandle::latch_only(latch),
            unreachable: None,
            view: named.as_ref().map(BodyView::of).unwrap_or_default(),
        });
    }
    let mut body = match &opts.body {
        Some(path) => BodyConfig::load(path)?,
        None => BodyConfig::kaspar_1c()?,
    };
    body.check_against(config)?;
    let mut sim = None;
    match opts.choice {
        RobotChoice::Sim => {
            let s = SimKaspar::start(&body, None)?;
            body = s.body_on_ports();
            sim = Some(s);
        }
        choice => {
            if let Some(protocol) = choice.protocol() {
                body.buses[0].protocol = protocol;
            }
            if let Some(port) = &opts.port {
                for i in 0..body.buses.len() {
                    let p = crate::robot::sim::link_for(Path::new(port), &body, i);
                    body.buses[i].port = p.to_string_lossy().into_owned();
                }
            }
            if let Some(baud) = opts.baud {
                body.buses[0].baud = baud;
            }
            body.validate()?;
        }
    }
    let view = BodyView::of(&body);
    let robot = Robot::connect_gated(body, serial_opener(), latch);
    let mut unreachable = Vec::new();
    for s in robot.status() {
        if let Some(why) = &s.lost {
            tracing::warn!("robot bus {} ({}) is not connected: {why}", s.name, s.port);
            unreachable.push(format!("bus {} on {}: {why}", s.name, s.port));
        }
    }
    Ok(RobotSetup {
        stop: robot.stop_handle(),
        body: Box::new(RobotBody::new(robot)),
        sim,
        unreachable: (!unreachable.is_empty()).then(|| unreachable.join("; ")),
        view,
    })
}
