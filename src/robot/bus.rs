//! The narrow servo-bus interface, in the bus's raw units, and opening a real port. Only [`crate::robot::Robot`]
//! holds buses: every command reaches them through its one clamping function.

use std::time::Duration;

use crate::robot::body::{BodyConfig, BusConfig, Protocol};

/// One servo's target in raw units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawGoal {
    pub id: u8,
    pub position: i32,
    /// Raw speed (Dynamixel, Maestro) or play time in 11.2 ms units (HerkuleX).
    pub speed: u32,
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum BusError {
    /// The port could not be opened or a read/write failed: the bus is lost. The operating system's error is
    /// kept as the source (shared, so that the error can be cloned into the status line and the stop's
    /// report).
    #[error("port error: {0}")]
    Io(#[source] std::sync::Arc<std::io::Error>),
    /// A servo did not answer (or answered garbage).
    #[error("servo {0} did not answer: {1}")]
    NoAnswer(u8, String),
    #[error("servo {0} is not on this bus")]
    UnknownServo(u8),
}

impl PartialEq for BusError {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (BusError::Io(a), BusError::Io(b)) => {
                a.kind() == b.kind() && a.to_string() == b.to_string()
            }
            (BusError::NoAnswer(a, x), BusError::NoAnswer(b, y)) => a == b && x == y,
            (BusError::UnknownServo(a), BusError::UnknownServo(b)) => a == b,
            _ => false,
        }
    }
}

impl Eq for BusError {}

impl From<std::io::Error> for BusError {
    fn from(e: std::io::Error) -> Self {
        BusError::Io(std::sync::Arc::new(e))
    }
}

impl BusError {
    /// A lost port, said in words (no operating-system error behind it: the port closed, not connected).
    pub fn port(why: impl Into<String>) -> Self {
        std::io::Error::other(why.into()).into()
    }

    /// Whether the bus itself is gone (rather than one servo).
    pub fn is_lost(&self) -> bool {
        matches!(self, BusError::Io(_))
    }
}

/// An alarm a servo raises about itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Alarm {
    Overload,
    Overheating,
    InputVoltage,
    AngleLimit,
    /// A controller's own error register (the Maestro's Get Errors bits): bytes lost or garbled on the line,
    /// a command it could not take.
    Controller(u16),
}

impl Alarm {
    /// Whether this alarm stops the robot (latched): a servo that is overloaded or overheating may be
    /// pressing against a child's hand, or about to fail.
    pub fn stops(self) -> bool {
        matches!(self, Alarm::Overload | Alarm::Overheating)
    }

    pub fn describe(self) -> String {
        match self {
            Alarm::Overload => "overload".into(),
            Alarm::Overheating => "overheating".into(),
            Alarm::InputVoltage => "input voltage out of range".into(),
            Alarm::AngleLimit => "angle limit".into(),
            Alarm::Controller(bits) => format!(
                "controller errors: {}",
                crate::robot::maestro::describe_errors(bits)
            ),
        }
    }

    /// The alarms of a Dynamixel 1.0 status error byte (and the same bits of the X series' hardware error
    /// status: input voltage 0x01, overheating 0x04, overload 0x20).
    pub fn from_dxl_bits(bits: u8) -> Vec<Alarm> {
        Self::from_bits(bits, [0x01, 0x02, 0x04, 0x20])
    }

    /// The alarms of a status byte whose bits for input voltage, angle limit, overheating and overload are
    /// `masks`, in that order.
    pub fn from_bits(bits: u8, masks: [u8; 4]) -> Vec<Alarm> {
        [
            Alarm::InputVoltage,
            Alarm::AngleLimit,
            Alarm::Overheating,
            Alarm::Overload,
        ]
        .into_iter()
        .zip(masks)
        .filter(|(_, m)| bits & m != 0)
        .map(|(a, _)| a)
        .collect()
    }
}

/// What a servo says of itself when the health check asks.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ServoHealth {
    pub alarms: Vec<Alarm>,
    /// Where the protocol has them.
    pub temperature_c: Option<f64>,
    pub voltage_v: Option<f64>,
}

pub trait ServoBus: Send {
    fn ping(&mut self, id: u8) -> Result<bool, BusError>;
    /// The health check of one servo: does it answer, which alarms it raises, its temperature and supply
    /// voltage where the protocol reports them. A servo that does not answer is `NoAnswer`.
    fn health(&mut self, id: u8) -> Result<ServoHealth, BusError> {
        if self.ping(id)? {
            Ok(ServoHealth::default())
        } else {
            Err(BusError::NoAnswer(id, "no answer to the ping".into()))
        }
    }
    fn read_position(&mut self, id: u8) -> Result<i32, BusError>;
    /// All goals at once (a sync write where the protocol has one).
    fn write_goals(&mut self, goals: &[RawGoal]) -> Result<(), BusError>;
    fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError>;
}

/// The read timeout of every bus: a servo answers within a millisecond or two.
pub const READ_TIMEOUT: Duration = Duration::from_millis(30);

/// Opens a real serial port with a read timeout.
pub fn open_port(path: &str, baud: u32) -> Result<Box<dyn serialport::SerialPort>, BusError> {
    advise_latency_timer(path);
    serialport::new(path, baud)
        .timeout(READ_TIMEOUT)
        .open()
        .map_err(|e| {
            let kind = match e.kind {
                serialport::ErrorKind::Io(k) => k,
                serialport::ErrorKind::NoDevice => std::io::ErrorKind::NotFound,
                _ => std::io::ErrorKind::Other,
            };
            std::io::Error::new(kind, format!("{path}: {e}")).into()
        })
}

/// USB-serial adapters (FTDI) buffer for 16 ms by default, which delays every servo answer: on Linux, set the
/// latency timer to 1 ms where permitted, and say how otherwise. Returns what was done, for the log.
pub fn advise_latency_timer(path: &str) -> Option<String> {
    let real = std::fs::canonicalize(path).ok()?;
    let name = real.file_name()?.to_str()?.to_string();
    let knob = format!("/sys/bus/usb-serial/devices/{name}/latency_timer");
    let current: u32 = std::fs::read_to_string(&knob).ok()?.trim().parse().ok()?;
    if current <= 1 {
        return None;
    }
    let msg = match std::fs::write(&knob, "1") {
        Ok(()) => format!("{name}: USB latency timer set from {current} ms to 1 ms"),
        Err(e) => format!(
            "{name}: the USB latency timer is {current} ms ({e}); for servo buses 1 ms is advised: \
             echo 1 | sudo tee {knob}"
        ),
    };
    tracing::warn!("{msg}");
    Some(msg)
}

/// Opens one bus of a body on a port with the driver of its protocol.
pub fn open_bus(
    body: &BodyConfig,
    bus_index: usize,
    bus: &BusConfig,
) -> Result<Box<dyn ServoBus>, BusError> {
    let port = open_port(&bus.port, bus.baud)?;
    let models: Vec<_> = body
        .joints
        .iter()
        .filter(|j| body.bus_of(j) == bus_index)
        .map(|j| (j.id, j.model))
        .collect();
    Ok(match bus.protocol {
        Protocol::Dynamixel1 | Protocol::Dynamixel2 => Box::new(
            crate::robot::dynamixel::DynamixelBus::new(port, bus.protocol, models),
        ),
        Protocol::Herkulex => Box::new(crate::robot::herkulex::HerkulexBus::new(port)),
        Protocol::Maestro => Box::new(crate::robot::maestro::MaestroBus::new(port)),
    })
}
