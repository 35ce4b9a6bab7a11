//! A running simulated Kaspar: a pseudo-terminal per bus (optionally behind a symbolic link that only a dead
//! simulator's link may be taken from), a thread per bus serving it, and the handles tests use to fault the
//! servos (power, alarms, a hand moving a joint) and to read what they were told.

use super::*;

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
    noise: super::LineNoise,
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

/// Why a simulated Kaspar could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A pseudo-terminal could not be opened or set up (`what` says which step).
    #[error("{what}")]
    Terminal {
        what: &'static str,
        #[source]
        source: nix::Error,
    },
    #[error("{} exists and is not a simulator's link: choose another --link path", .0.display())]
    NotALink(PathBuf),
    #[error("{} is a link to {}, not a simulator's: choose another --link path", link.display(), target.display())]
    LinksElsewhere { link: PathBuf, target: PathBuf },
    #[error(
        "{} is the link of a simulator that may still be running ({}): stop it, or choose another path",
        link.display(),
        target.display()
    )]
    StillServed { link: PathBuf, target: PathBuf },
    /// Reading, replacing or making a link failed (`what` is the verb).
    #[error("{what} {}", path.display())]
    Link {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn open_pty() -> Result<(File, OwnedFd, PathBuf), SimError> {
    let step = |what| move |source| SimError::Terminal { what, source };
    let pty = nix::pty::openpty(None, None).map_err(step("opening a pseudo-terminal"))?;
    // raw on the servo side too, so nothing is echoed or translated before the driver sets its own modes
    let mut t = nix::sys::termios::tcgetattr(&pty.slave).map_err(step("reading terminal modes"))?;
    nix::sys::termios::cfmakeraw(&mut t);
    nix::sys::termios::tcsetattr(&pty.slave, nix::sys::termios::SetArg::TCSANOW, &t)
        .map_err(step("setting raw mode"))?;
    let path =
        nix::unistd::ttyname(pty.slave.as_fd()).map_err(step("naming the pseudo-terminal"))?;
    Ok((File::from(pty.master), pty.slave, path))
}

fn link_error(what: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> SimError {
    let path = path.to_path_buf();
    move |source| SimError::Link { what, path, source }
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
pub fn clear_stale_link(link: &Path) -> Result<(), SimError> {
    let Ok(meta) = std::fs::symlink_metadata(link) else {
        return Ok(());
    };
    if !meta.file_type().is_symlink() {
        return Err(SimError::NotALink(link.to_path_buf()));
    }
    let target = std::fs::read_link(link).map_err(link_error("reading", link))?;
    let (link, target) = (link.to_path_buf(), target);
    if !target.starts_with("/dev/pts") && !is_process_terminal(&target) {
        return Err(SimError::LinksElsewhere { link, target });
    }
    // a simulator's link names its own process's end of the terminal: gone with the process
    if target.exists() && pty_has_a_server(&target) {
        return Err(SimError::StillServed { link, target });
    }
    std::fs::remove_file(&link).map_err(link_error("replacing", &link))
}

/// Whether `path` is a process's open terminal as a simulator links it: `/proc/<pid>/fd/<n>`.
fn is_process_terminal(path: &Path) -> bool {
    let parts: Vec<&str> = path.to_str().unwrap_or_default().split('/').collect();
    matches!(parts.as_slice(), ["", "proc", pid, "fd", n]
        if pid.parse::<u32>().is_ok() && n.parse::<u32>().is_ok())
}

/// What a simulator's link points at: this process's own descriptor of the terminal (`/proc/<pid>/fd/<n>`),
/// which vanishes with the process, so a link a killed simulator left behind dangles rather than naming
/// whatever terminal later gets the same number (another simulator's).
fn process_terminal(slave: &OwnedFd) -> PathBuf {
    use std::os::fd::AsRawFd;
    PathBuf::from(format!(
        "/proc/{}/fd/{}",
        std::process::id(),
        slave.as_raw_fd()
    ))
}

impl SimKaspar {
    /// The links made for the buses, removed when the simulator stops.
    pub fn links(&self) -> &[PathBuf] {
        &self.links
    }

    /// Starts the simulator for a body: one pseudo-terminal per bus, each served by its own thread. With
    /// `link`, bus paths are made symbolic links there (taking over only a dead simulator's link).
    pub fn start(body: &BodyConfig, link: Option<&Path>) -> Result<Self, SimError> {
        Self::start_standing(body, link, &[])
    }

    /// Like [`SimKaspar::start`], with the servos of the joints named in `stand` standing at those degrees
    /// rather than at rest (a Kaspar whose limp joints were moved while it was off), torque off.
    pub fn start_standing(
        body: &BodyConfig,
        link: Option<&Path>,
        stand: &[(String, f64)],
    ) -> Result<Self, SimError> {
        let stop = Arc::new(AtomicBool::new(false));
        let log = Arc::new(Mutex::new(SimLog::default()));
        let hand = Arc::new(Mutex::new(Vec::new()));
        let powered = Arc::new(AtomicBool::new(true));
        let alarms = Arc::new(Mutex::new(Vec::new()));
        let noise = Arc::new(Mutex::new(Vec::new()));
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
                    std::os::unix::fs::symlink(process_terminal(&slave), &l)
                        .map_err(link_error("linking", &l))?;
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
                noise: noise.clone(),
                ..SimBus::model(body, i)
            };
            for (name, deg) in stand {
                if let Some(j) = body.joint_index(name).map(|j| &body.joints[j])
                    && body.bus_of(j) == i
                {
                    sim.stand(j.id, j.model.degrees_to_raw(*deg));
                }
            }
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
            noise,
        })
    }

    /// Bytes that reach bus `bus` from the line itself (a loose wire, another program writing to the port),
    /// read by the servos before what the driver sends next.
    pub fn line_noise(&self, bus: usize, bytes: &[u8]) {
        self.noise.lock().push((bus, 0, bytes.to_vec()));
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
                    // a controller's errors come from what it is sent (a malformed command)
                    Alarm::Controller(_) => 0,
                }
            });
            self.alarms.lock().push((b.bus_of(j), j.id, bits));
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
            self.hand
                .lock()
                .push((b.bus_of(j), j.id, j.model.degrees_to_raw(degrees)));
        }
    }

    /// A copy of everything the servos were told so far.
    pub fn log(&self) -> SimLog {
        self.log.lock().clone()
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
            got.sort_unstable();
            want.sort_unstable();
            (!want.is_empty() && got == want).then(|| name.clone())
        })
    }

    /// Stops the threads and removes the links.
    pub fn shutdown(mut self) {
        self.stop_now();
    }

    /// Stops the threads and removes the links (a Kaspar switched off), and returns everything its servos
    /// were told up to the end.
    pub fn shutdown_with_log(mut self) -> SimLog {
        self.stop_now();
        self.log()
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
