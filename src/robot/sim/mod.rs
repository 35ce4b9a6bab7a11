//! The simulated Kaspar: for each bus of a body, a pseudo-terminal whose far end answers the bus's protocol
//! like real servos (ping, read, write, sync write, torque, status packets with the right checksums), with
//! each joint moving toward its goal at the commanded speed. The real drivers open the pseudo-terminal as a
//! serial port, so what is tested is the real serial code path. Everything the servos were told is logged,
//! with any goal outside a joint's safe range, for tests to check from the servos' side.

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context;
use nix::poll::{PollFd, PollFlags, PollTimeout, poll};

use crate::robot::body::{BodyConfig, JointConfig, Protocol, ServoModel};

mod dynamixel;
mod herkulex;
mod maestro;

/// One goal batch as it arrived: time since the simulator started, bus, and (id, raw goal) pairs.
pub type GoalBatch = (Duration, usize, Vec<(u8, i32)>);

/// One thing a servo was told, in the order the bytes arrived on its bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ServoEvent {
    /// A goal position (raw) and the speed it was to be reached at, degrees per second.
    Goal {
        bus: usize,
        id: u8,
        raw: i32,
        speed_deg_s: f64,
    },
    Torque {
        bus: usize,
        id: u8,
        on: bool,
    },
    /// A ping the servo answered (the health check).
    Ping {
        bus: usize,
        id: u8,
    },
}

/// What the simulated servos were told.
#[derive(Debug, Default, Clone)]
pub struct SimLog {
    /// Goals and torque changes of every bus, in the order they arrived (the servos' own view).
    pub events: Vec<ServoEvent>,
    /// Every goal batch as it arrived: (bus, [(id, raw goal)]), with the time since the simulator started.
    pub batches: Vec<GoalBatch>,
    /// Torque changes: (bus, id, on).
    pub torque: Vec<(usize, u8, bool)>,
    /// Goals outside a joint's safe range (should stay empty).
    pub out_of_range: Vec<String>,
    /// Packets that did not decode (bad checksum, garbage).
    pub bad_packets: usize,
    pub packets: usize,
}

#[derive(Debug, Clone)]
struct SimServo {
    joint: JointConfig,
    pos_raw: f64,
    goal_raw: f64,
    /// The speed limit, raw units per second.
    speed_raw_s: f64,
    /// The acceleration limit, raw units per second squared (0: none; the Maestro's Set Acceleration).
    accel_raw_s2: f64,
    /// The present speed while accelerating, raw units per second.
    vel_raw_s: f64,
    torque: bool,
    /// The register file: a Dynamixel control table, or the HerkuleX RAM map (empty for an RC servo).
    regs: Vec<u8>,
    /// The HerkuleX EEP map (its RAM holds a copy of EEP 6.. from address 0 on); empty for other servos.
    eep: Vec<u8>,
    /// The alarms the servo raises, as Dynamixel 1.0 status error bits (overload 0x20, overheating 0x04,
    /// input voltage 0x01, angle limit 0x02); each protocol reports them its own way.
    alarm: u8,
}

impl SimServo {
    fn new(joint: &JointConfig) -> Self {
        let rest = joint.model.degrees_to_raw(joint.rest_deg) as f64;
        let (regs, eep) = match joint.model {
            ServoModel::Ax12 | ServoModel::Mx28 | ServoModel::Xm430 => {
                (dynamixel::control_table(joint), Vec::new())
            }
            ServoModel::Drs0101 => {
                let eep = herkulex::factory_eep(joint.id);
                (herkulex::ram_from(&eep), eep)
            }
            ServoModel::Rc => (Vec::new(), Vec::new()),
        };
        let mut servo = Self {
            joint: joint.clone(),
            pos_raw: rest,
            goal_raw: rest,
            speed_raw_s: 0.0,
            accel_raw_s2: 0.0,
            vel_raw_s: 0.0,
            torque: false,
            regs,
            eep,
            alarm: 0,
        };
        servo.set_alarm(0);
        servo
    }

    /// Raises alarms (Dynamixel 1.0 bits) and shows them where the model keeps them.
    fn set_alarm(&mut self, bits: u8) {
        self.alarm = bits;
        match self.joint.model {
            ServoModel::Ax12 | ServoModel::Mx28 | ServoModel::Xm430 => dynamixel::show_alarm(self),
            ServoModel::Drs0101 => herkulex::show_alarm(self),
            ServoModel::Rc => {}
        }
    }

    fn advance(&mut self, dt: f64) {
        if !self.torque {
            self.vel_raw_s = 0.0;
            return;
        }
        let d = self.goal_raw - self.pos_raw;
        let vel = if self.accel_raw_s2 > 0.0 {
            // speeds up by the acceleration, and slows down in time to stop at the goal
            let can_stop = (2.0 * self.accel_raw_s2 * d.abs()).sqrt();
            (self.vel_raw_s + self.accel_raw_s2 * dt)
                .min(self.speed_raw_s)
                .min(can_stop.max(self.accel_raw_s2 * dt))
        } else {
            self.speed_raw_s
        };
        let step = vel * dt;
        if d.abs() <= step {
            self.pos_raw = self.goal_raw;
            self.vel_raw_s = 0.0;
        } else {
            self.pos_raw += step * d.signum();
            self.vel_raw_s = vel;
        }
    }

    /// Whether the servo is still on its way to its goal.
    fn moving(&self) -> bool {
        self.torque && (self.goal_raw - self.pos_raw).abs() >= 0.5
    }

    fn raw_per_s(&self, deg_per_s: f64) -> f64 {
        deg_per_s * self.joint.model.steps_per_degree()
    }
}

/// Takes the requests for bus `index` out of a list shared by every bus thread: (bus, id, value).
fn take_mine<T>(shared: &Mutex<Vec<(usize, u8, T)>>, index: usize) -> Vec<(usize, u8, T)> {
    let mut all = shared.lock().unwrap_or_else(|p| p.into_inner());
    let (mine, others): (Vec<_>, Vec<_>) = all.drain(..).partition(|(bus, _, _)| *bus == index);
    *all = others;
    mine
}

/// One simulated bus: its servos and its byte stream.
pub struct SimBus {
    index: usize,
    protocol: Protocol,
    servos: Vec<SimServo>,
    input: Vec<u8>,
    last: Instant,
    started: Instant,
    log: Arc<Mutex<SimLog>>,
    hand: Arc<Mutex<Vec<(usize, u8, i32)>>>,
    /// The servos' supply: while off they hear nothing and answer nothing, and come back limp.
    powered: Arc<AtomicBool>,
    was_powered: bool,
    /// Alarms to raise, waiting for the bus thread: (bus, id, Dynamixel 1.0 bits).
    alarms: Arc<Mutex<Vec<(usize, u8, u8)>>>,
    /// The Maestro's error bits since they were last read.
    maestro_errors: u16,
    /// Time stands still but for [`SimBus::run_for`] (tests of the servos' behaviour).
    frozen: bool,
}

impl SimBus {
    /// The servos of bus `index` of a body on their own, without a terminal or a thread: bytes in, answers
    /// out ([`SimBus::answer`]). For tests of the servos' behaviour and for fuzzing the servos' side.
    pub fn model(body: &BodyConfig, index: usize) -> Self {
        let protocol = body
            .buses
            .get(index)
            .map_or(Protocol::Dynamixel1, |b| b.protocol);
        let servos = body
            .joints
            .iter()
            .filter(|j| body.bus_of(j) == index)
            .map(SimServo::new)
            .collect();
        Self {
            index,
            protocol,
            servos,
            input: Vec::new(),
            last: Instant::now(),
            started: Instant::now(),
            log: Arc::new(Mutex::new(SimLog::default())),
            hand: Arc::new(Mutex::new(Vec::new())),
            powered: Arc::new(AtomicBool::new(true)),
            was_powered: true,
            alarms: Arc::new(Mutex::new(Vec::new())),
            maestro_errors: 0,
            frozen: false,
        }
    }

    /// What the servos answer to `bytes` (which may hold several packets, or part of one).
    pub fn answer(&mut self, bytes: &[u8]) -> Vec<u8> {
        self.handle(bytes)
    }

    /// Stops the wall clock for this bus: the servos move only in [`SimBus::run_for`].
    pub fn freeze(&mut self) {
        self.frozen = true;
    }

    /// Lets `d` pass for the servos, in steps of 10 ms at most.
    pub fn run_for(&mut self, d: Duration) {
        let mut left = d.as_secs_f64();
        while left > 1e-9 {
            let dt = left.min(0.01);
            for s in &mut self.servos {
                s.advance(dt);
            }
            left -= dt;
        }
    }

    /// Follows the servos' supply: losing it leaves every servo limp, as a real servo without power.
    fn follow_power(&mut self) -> bool {
        let on = self.powered.load(Ordering::SeqCst);
        if on != self.was_powered {
            self.was_powered = on;
            if !on {
                for s in &mut self.servos {
                    s.torque = false;
                    s.goal_raw = s.pos_raw;
                }
            }
        }
        on
    }

    fn servo(&mut self, id: u8) -> Option<&mut SimServo> {
        self.servos.iter_mut().find(|s| s.joint.id == id)
    }

    fn tick(&mut self) {
        self.advance_only();
        self.apply_hand();
    }

    /// Joints moved by hand since the last look. Called after the bytes that arrived are handled, so a torque
    /// off that was sent before the hand moved is in force.
    fn apply_hand(&mut self) {
        let moved = take_mine(&self.hand, self.index);
        for (_, id, raw) in moved {
            if let Some(s) = self.servo(id) {
                // only a servo without torque gives way to a hand
                if !s.torque {
                    s.pos_raw = raw as f64;
                    s.goal_raw = raw as f64;
                }
            }
        }
    }

    fn log(&self) -> std::sync::MutexGuard<'_, SimLog> {
        self.log.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn set_goal(&mut self, id: u8, raw: i32, speed_raw_s: f64, batch: &mut Vec<(u8, i32)>) {
        let range_msg = self.servo(id).and_then(|s| {
            let deg = s.joint.model.raw_to_degrees(raw);
            let tol = 1.0 / s.joint.model.steps_per_degree();
            (deg < s.joint.min_deg - tol || deg > s.joint.max_deg + tol).then(|| {
                format!(
                    "{} (id {id}) got {deg:.2} deg, outside [{}, {}]",
                    s.joint.name, s.joint.min_deg, s.joint.max_deg
                )
            })
        });
        if let Some(m) = range_msg {
            self.log().out_of_range.push(m);
        }
        let bus = self.index;
        if let Some(s) = self.servo(id) {
            s.goal_raw = raw as f64;
            s.speed_raw_s = speed_raw_s;
            let speed_deg_s = speed_raw_s / s.joint.model.steps_per_degree();
            batch.push((id, raw));
            self.log().events.push(ServoEvent::Goal {
                bus,
                id,
                raw,
                speed_deg_s,
            });
        }
    }

    fn set_torque(&mut self, id: u8, on: bool) {
        let index = self.index;
        if let Some(s) = self.servo(id) {
            s.torque = on;
            if !on {
                s.goal_raw = s.pos_raw;
            }
            self.log().torque.push((index, id, on));
            self.log()
                .events
                .push(ServoEvent::Torque { bus: index, id, on });
        }
    }

    fn finish_batch(&mut self, batch: Vec<(u8, i32)>) {
        if !batch.is_empty() {
            let t = self.started.elapsed();
            let index = self.index;
            self.log().batches.push((t, index, batch));
        }
    }

    /// Consumes what arrived; returns the answers to send.
    fn handle(&mut self, bytes: &[u8]) -> Vec<u8> {
        self.advance_only();
        let raised = take_mine(&self.alarms, self.index);
        for (_, id, bits) in raised {
            if let Some(s) = self.servo(id) {
                s.set_alarm(bits);
            }
        }
        self.input.extend_from_slice(bytes);
        let mut out = Vec::new();
        loop {
            let done = match self.protocol {
                Protocol::Dynamixel1 => self.step_dxl(false, &mut out),
                Protocol::Dynamixel2 => self.step_dxl(true, &mut out),
                Protocol::Herkulex => self.step_herkulex(&mut out),
                Protocol::Maestro => self.step_maestro(&mut out),
            };
            if done {
                break;
            }
        }
        self.apply_hand();
        out
    }

    fn advance_only(&mut self) {
        let now = Instant::now();
        let dt = (now - self.last).as_secs_f64();
        self.last = now;
        if self.frozen {
            return;
        }
        for s in &mut self.servos {
            s.advance(dt);
        }
    }
}

/// A running simulated Kaspar.
pub struct SimKaspar {
    /// The serial port path of each bus (the pseudo-terminal, or its link).
    pub ports: Vec<PathBuf>,
    links: Vec<PathBuf>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    log: Arc<Mutex<SimLog>>,
    body: BodyConfig,
    /// Joints moved by hand, waiting for their bus thread: (bus, id, raw position).
    hand: Arc<Mutex<Vec<(usize, u8, i32)>>>,
    powered: Arc<AtomicBool>,
    alarms: Arc<Mutex<Vec<(usize, u8, u8)>>>,
}

/// Where bus `i`'s link goes when the first bus's link is `link`: `link` itself, then `link-<bus name>`.
pub fn link_for(link: &Path, body: &BodyConfig, i: usize) -> PathBuf {
    if i == 0 {
        link.to_path_buf()
    } else {
        let mut s = link.as_os_str().to_owned();
        s.push(format!("-{}", body.buses[i].name));
        PathBuf::from(s)
    }
}

fn open_pty() -> anyhow::Result<(File, OwnedFd, PathBuf)> {
    let pty = nix::pty::openpty(None, None).context("opening a pseudo-terminal")?;
    // raw on the servo side too, so nothing is echoed or translated before the driver sets its own modes
    let mut t = nix::sys::termios::tcgetattr(&pty.slave).context("reading terminal modes")?;
    nix::sys::termios::cfmakeraw(&mut t);
    nix::sys::termios::tcsetattr(&pty.slave, nix::sys::termios::SetArg::TCSANOW, &t)
        .context("setting raw mode")?;
    let path = nix::unistd::ttyname(pty.slave.as_fd()).context("naming the pseudo-terminal")?;
    Ok((File::from(pty.master), pty.slave, path))
}

/// Whether a pseudo-terminal still has its server side (a simulator) open: its far end hung up otherwise.
/// A driver may still hold the terminal open while it retries the lost simulator; that does not count.
fn pty_has_a_server(pts: &Path) -> bool {
    use nix::fcntl::{OFlag, open};
    use nix::sys::stat::Mode;
    let Ok(fd) = open(
        pts,
        OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_NONBLOCK,
        Mode::empty(),
    ) else {
        return false;
    };
    let mut fds = [PollFd::new(fd.as_fd(), PollFlags::POLLOUT)];
    match poll(&mut fds, PollTimeout::ZERO) {
        Ok(_) => !fds[0]
            .revents()
            .is_some_and(|r| r.intersects(PollFlags::POLLHUP | PollFlags::POLLERR)),
        Err(_) => false,
    }
}

/// Makes room for a simulator's link at `link`: nothing there is fine; a link to a pseudo-terminal that is
/// gone or hung up (a simulator that was killed) is removed; anything else (a file, a device, a live simulator's link,
/// a link elsewhere) is refused and left alone.
pub fn clear_stale_link(link: &Path) -> anyhow::Result<()> {
    let Ok(meta) = std::fs::symlink_metadata(link) else {
        return Ok(());
    };
    if !meta.file_type().is_symlink() {
        anyhow::bail!(
            "{} exists and is not a simulator's link: choose another --link path",
            link.display()
        );
    }
    let target = std::fs::read_link(link).with_context(|| format!("reading {}", link.display()))?;
    if !target.starts_with("/dev/pts") {
        anyhow::bail!(
            "{} is a link to {}, not a simulator's: choose another --link path",
            link.display(),
            target.display()
        );
    }
    if pty_has_a_server(&target) {
        anyhow::bail!(
            "{} is the link of a simulator that may still be running ({}): stop it, or choose another path",
            link.display(),
            target.display()
        );
    }
    std::fs::remove_file(link).with_context(|| format!("replacing {}", link.display()))
}

impl SimKaspar {
    /// The links made for the buses, removed when the simulator stops.
    pub fn links(&self) -> &[PathBuf] {
        &self.links
    }

    /// Starts the simulator for a body: one pseudo-terminal per bus, each served by its own thread. With
    /// `link`, bus paths are made symbolic links there (taking over only a dead simulator's link).
    pub fn start(body: &BodyConfig, link: Option<&Path>) -> anyhow::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let log = Arc::new(Mutex::new(SimLog::default()));
        let hand = Arc::new(Mutex::new(Vec::new()));
        let powered = Arc::new(AtomicBool::new(true));
        let alarms = Arc::new(Mutex::new(Vec::new()));
        let started = Instant::now();
        let mut ports = Vec::new();
        let mut links = Vec::new();
        let mut threads = Vec::new();
        // the links are checked before any terminal of ours is opened (a new terminal may get the number a
        // dead simulator's link still names)
        if let Some(l) = link {
            for i in 0..body.buses.len() {
                clear_stale_link(&link_for(l, body, i))?;
            }
        }
        for i in 0..body.buses.len() {
            let (mut master, slave, path) = open_pty()?;
            let port = match link {
                Some(l) => {
                    let l = link_for(l, body, i);
                    std::os::unix::fs::symlink(&path, &l)
                        .with_context(|| format!("linking {}", l.display()))?;
                    links.push(l.clone());
                    l
                }
                None => path.clone(),
            };
            ports.push(port);
            let mut sim = SimBus {
                started,
                log: log.clone(),
                hand: hand.clone(),
                powered: powered.clone(),
                alarms: alarms.clone(),
                ..SimBus::model(body, i)
            };
            let stop = stop.clone();
            threads.push(std::thread::spawn(move || {
                // the servo side keeps the terminal's own end open, so a driver can close and reopen it
                let _slave = slave;
                let mut buf = [0u8; 512];
                while !stop.load(Ordering::Relaxed) {
                    let ready = {
                        let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
                        poll(&mut fds, PollTimeout::from(50u16)).unwrap_or(0)
                    };
                    if ready == 0 {
                        sim.follow_power();
                        sim.tick();
                        continue;
                    }
                    match master.read(&mut buf) {
                        Ok(0) => std::thread::sleep(Duration::from_millis(5)),
                        // without power the bytes go nowhere
                        Ok(_) if !sim.follow_power() => sim.input.clear(),
                        Ok(n) => {
                            let answer = sim.handle(&buf[..n]);
                            if !answer.is_empty() && master.write_all(&answer).is_err() {
                                break;
                            }
                        }
                        // EIO while no driver holds the port open: wait for one
                        Err(_) => std::thread::sleep(Duration::from_millis(5)),
                    }
                }
            }));
        }
        Ok(Self {
            ports,
            links,
            stop,
            threads,
            log,
            body: body.clone(),
            hand,
            powered,
            alarms,
        })
    }

    /// Makes a joint's servo raise alarms, or clears them with an empty list: it reports them as its protocol
    /// does (a Dynamixel 1.0 status error byte, the 2.0 alert bit and hardware error status, HerkuleX STAT),
    /// and an overheating servo reads hot.
    pub fn set_alarms(&self, joint: &str, alarms: &[crate::robot::bus::Alarm]) {
        use crate::robot::bus::Alarm;
        let b = &self.body;
        if let Some(j) = b.joint_index(joint).map(|i| &b.joints[i]) {
            let bits = alarms.iter().fold(0u8, |m, a| {
                m | match a {
                    Alarm::InputVoltage => 0x01,
                    Alarm::AngleLimit => 0x02,
                    Alarm::Overheating => 0x04,
                    Alarm::Overload => 0x20,
                }
            });
            self.alarms
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .push((b.bus_of(j), j.id, bits));
        }
    }

    /// Switches the servos' supply off or on (a switch in the supply line, a flat battery): without it the
    /// servos answer nothing and go limp; with it again they answer, still limp until told otherwise.
    pub fn set_powered(&self, on: bool) {
        self.powered.store(on, Ordering::SeqCst);
    }

    /// Moves a joint by hand, as a child moving Kaspar's arm does: it gives way only where its torque is off.
    pub fn move_by_hand(&self, joint: &str, degrees: f64) {
        let b = &self.body;
        if let Some(j) = b.joint_index(joint).map(|i| &b.joints[i]) {
            self.hand.lock().unwrap_or_else(|p| p.into_inner()).push((
                b.bus_of(j),
                j.id,
                j.model.degrees_to_raw(degrees),
            ));
        }
    }

    /// A copy of everything the servos were told so far.
    pub fn log(&self) -> SimLog {
        self.log.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    pub fn body(&self) -> &BodyConfig {
        &self.body
    }

    /// The body with its bus ports pointing at this simulator.
    pub fn body_on_ports(&self) -> BodyConfig {
        let mut b = self.body.clone();
        for (bus, port) in b.buses.iter_mut().zip(&self.ports) {
            bus.port = port.to_string_lossy().into_owned();
        }
        b
    }

    /// Which named pose a goal batch matches exactly (the raw goals of every joint of the pose), if any.
    pub fn pose_of(&self, bus: usize, batch: &[(u8, i32)]) -> Option<String> {
        let b = &self.body;
        b.poses.iter().find_map(|(name, pose)| {
            let expect: Vec<(u8, i32)> = pose
                .iter()
                .filter_map(|(j, deg)| {
                    let joint = &b.joints[b.joint_index(j)?];
                    (b.bus_of(joint) == bus).then(|| {
                        let deg = deg.clamp(joint.min_deg, joint.max_deg);
                        (joint.id, joint.model.degrees_to_raw(deg))
                    })
                })
                .collect();
            let mut got = batch.to_vec();
            let mut want = expect.clone();
            got.sort();
            want.sort();
            (!want.is_empty() && got == want).then(|| name.clone())
        })
    }

    /// Stops the threads and removes the links.
    pub fn shutdown(mut self) {
        self.stop_now();
    }

    fn stop_now(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        for l in self.links.drain(..) {
            let _ = std::fs::remove_file(l);
        }
    }
}

impl Drop for SimKaspar {
    fn drop(&mut self) {
        self.stop_now();
    }
}
