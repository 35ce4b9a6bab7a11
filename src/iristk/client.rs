//! The client thread of the broker link: connecting and reconnecting (a broker that does not say CONNECTED in
//! time is dropped), subscribing, writing the published events, turning what the readers pass on (presses,
//! commands, malformed lines) into the session's commands, and saying once a second what the rate limits
//! dropped.

use super::*;

/// The client thread's state.
pub(super) struct Client {
    pub(super) current: Current,
    pub(super) opts: IristkOptions,
    pub(super) publisher: Publisher,
    pub(super) debouncer: Debouncer,
    pub(super) started: Instant,
    pub(super) sink: Box<dyn Fn(Command) + Send>,
    pub(super) state: Arc<Mutex<LinkState>>,
    pub(super) stop: Arc<AtomicBool>,
    pub(super) tx: SyncSender<Input>,
    /// The kinds of malformed input already recorded (each is recorded once).
    pub(super) warned: HashSet<String>,
    /// The allowances of presses, stops and commands, shared with the connections' readers.
    pub(super) limits: Arc<Mutex<reader::Limits>>,
    /// What the timeline last heard of the broker (connected or not), to record changes only.
    pub(super) recorded_connected: Option<bool>,
    pub(super) session_started: bool,
    pub(super) next_id: u64,
    pub(super) connection: u64,
}

/// One connection to the broker.
pub(super) struct Connection {
    pub(super) stream: TcpStream,
    pub(super) filter: NameFilter,
    pub(super) connected: bool,
    /// When the connection was made, for the broker's CONNECTED.
    pub(super) opened: Instant,
}

impl Client {
    pub(super) fn run(&mut self, rx: &Receiver<Input>) {
        let mut conn: Option<Connection> = None;
        let mut next_try = Instant::now();
        while !self.stop.load(Ordering::SeqCst) {
            self.tell_dropped(false);
            if let Some(c) = &conn
                && !c.connected
                && c.opened.elapsed() > HANDSHAKE_DEADLINE
            {
                drop_connection(&mut conn);
                self.set_lost(&LinkError::NoHandshake {
                    address: self.opts.address.clone(),
                    within: HANDSHAKE_DEADLINE,
                });
            }
            if conn.is_none() && Instant::now() >= next_try {
                next_try = Instant::now() + RECONNECT_EVERY;
                match self.connect() {
                    Ok(c) => conn = Some(c),
                    Err(why) => self.set_lost(&why),
                }
            }
            let input = match rx.recv_timeout(Duration::from_millis(100)) {
                Ok(i) => i,
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => break,
            };
            match input {
                Input::Recorded(kind) => {
                    match kind {
                        EventKind::Started => self.session_started = true,
                        // before it is published: the module that answers it finds its press allowed
                        // and its press is a new one, not a bounce of the last answer (a `--fast` session
                        // asks again within milliseconds of real time)
                        EventKind::AwaitFeedback { .. } => {
                            self.limits.lock().grant_press(self.started.elapsed());
                            self.debouncer.forget_presses();
                        }
                        _ => {}
                    }
                    let out = self.publisher.publish(&kind);
                    if let Some(c) = conn.as_mut()
                        && c.connected
                        && let Err(why) = self.send_all(c, out)
                    {
                        drop_connection(&mut conn);
                        self.set_lost(&why);
                    }
                }
                Input::Broker {
                    connection,
                    message,
                } if connection == self.connection => {
                    if let Err(why) = self.on_broker(&mut conn, message) {
                        drop_connection(&mut conn);
                        self.set_lost(&why);
                    }
                }
                Input::Broker { .. } => {} // from a connection already replaced
            }
        }
        self.tell_dropped(true);
        // what the session recorded last (its end) still goes out, then leave as IrisTK's own modules do
        while let Ok(Input::Recorded(kind)) = rx.try_recv() {
            let out = self.publisher.publish(&kind);
            if let Some(c) = conn.as_mut()
                && c.connected
                && self.send_all(c, out).is_err()
            {
                break;
            }
        }
        if let Some(c) = conn.as_mut() {
            let _ = c.stream.write_all(Header::Close.line().as_bytes());
        }
        drop_connection(&mut conn);
    }

    fn connect(&mut self) -> Result<Connection, LinkError> {
        let addrs: Vec<_> = self
            .opts
            .address
            .to_socket_addrs()
            .map_err(|source| LinkError::Resolve {
                address: self.opts.address.clone(),
                source,
            })?
            .collect();
        let mut last = LinkError::NoAddress {
            address: self.opts.address.clone(),
        };
        for addr in addrs {
            match TcpStream::connect_timeout(&addr, Duration::from_secs(1)) {
                Ok(stream) => {
                    let _ = stream.set_nodelay(true);
                    let _ = stream.set_write_timeout(Some(Duration::from_secs(2)));
                    let mut stream = stream;
                    let hello = format!(
                        "{}{}",
                        Header::Connect {
                            ticket: self.opts.ticket.clone(),
                            name: self.opts.name.clone(),
                        }
                        .line(),
                        Header::Subscribe(SUBSCRIBES.into()).line()
                    );
                    stream
                        .write_all(hello.as_bytes())
                        .map_err(|source| LinkError::Connect { addr, source })?;
                    let reader = stream
                        .try_clone()
                        .map_err(|source| LinkError::Connect { addr, source })?;
                    self.connection += 1;
                    reader::Reader::new(
                        self.connection,
                        self.tx.clone(),
                        self.limits.clone(),
                        self.started,
                    )
                    .spawn(reader);
                    *self.current.lock() =
                        stream.try_clone().ok().map(|s| (s, NameFilter::default()));
                    return Ok(Connection {
                        stream,
                        filter: NameFilter::default(),
                        connected: false,
                        opened: Instant::now(),
                    });
                }
                Err(source) => last = LinkError::Connect { addr, source },
            }
        }
        Err(last)
    }

    fn on_broker(
        &mut self,
        conn: &mut Option<Connection>,
        message: FromBroker,
    ) -> Result<(), LinkError> {
        let Some(c) = conn.as_mut() else {
            return Ok(());
        };
        match message {
            FromBroker::Subscribe(filter) => {
                c.filter = NameFilter::parse(&filter);
                if let Some((_, f)) = self.current.lock().as_mut() {
                    *f = c.filter.clone();
                }
            }
            FromBroker::Connected if c.connected => {} // said again: nothing new
            FromBroker::Connected => {
                c.connected = true;
                self.set_state(LinkState::Connected);
                if self.recorded_connected != Some(true) {
                    self.recorded_connected = Some(true);
                    (self.sink)(Command::PartStatus {
                        part: PART,
                        connected: true,
                        detail: format!("{} (ticket {})", self.opts.address, self.opts.ticket),
                    });
                }
                // a module that joined while the broker was away learns which session this is
                if self.session_started {
                    self.send_all(c, vec![self.publisher.started()])?;
                }
            }
            FromBroker::Event(name, body) => self.on_event(&name, &body),
            FromBroker::Malformed(kind, message) => self.warn_once(&kind, &message),
            FromBroker::Gone(why) => return Err(why),
        }
        Ok(())
    }

    fn on_event(&mut self, name: &str, body: &[u8]) {
        let obj = match wire::parse_event_body(name, body) {
            Ok(o) => o,
            Err(e) => return self.warn_once(&format!("{name}: {}", e.kind()), &e.to_string()),
        };
        match events::asked(name, &obj) {
            Ok(None) => {}
            Ok(Some(Asked::Press(value))) => {
                // a press is the button going down and up again, through the box's debounce
                let now = self.started.elapsed();
                let down = match value {
                    crate::game::Feedback::Green => Buttons {
                        green: true,
                        ..Buttons::default()
                    },
                    crate::game::Feedback::Red => Buttons {
                        red: true,
                        ..Buttons::default()
                    },
                };
                let mut presses = self.debouncer.update(now, down);
                presses.extend(self.debouncer.update(now, Buttons::default()));
                for p in presses {
                    (self.sink)(from_broker(press_command(&p)));
                }
            }
            Ok(Some(Asked::Stop)) => (self.sink)(Command::Stop),
            Ok(Some(Asked::Command(c))) => (self.sink)(c),
            Err(e) => self.warn_once(&format!("{name}: fields"), &e.to_string()),
        }
    }

    /// What the rate limits dropped, as one warning a second for each kind (`all`: whatever is left, at the
    /// end).
    fn tell_dropped(&mut self, all: bool) {
        let now = (!all).then(|| self.started.elapsed());
        let told = self.limits.lock().dropped(now);
        for message in told {
            (self.sink)(Command::PartWarning {
                part: PART,
                message,
            });
        }
    }

    fn warn_once(&mut self, kind: &str, message: &str) {
        if self.warned.insert(kind.to_string()) {
            (self.sink)(Command::PartWarning {
                part: PART,
                message: format!("{message} (ignored; said once for this kind)"),
            });
        }
    }

    fn send_all(
        &mut self,
        c: &mut Connection,
        out: Vec<events::Outgoing>,
    ) -> Result<(), LinkError> {
        for (name, params) in out {
            // as IrisTK's own clients do: only what some module of the ticket subscribes to
            if !c.filter.accepts(&name) {
                continue;
            }
            let json = wire::event_json(
                &name,
                &self.opts.name,
                &format!("{}.{}", self.opts.name, self.next_id),
                &timestamp(),
                params,
            );
            self.next_id += 1;
            // one writer at a time: the leaver of a signal may write on this socket too
            let _one = self.current.lock();
            c.stream
                .write_all(&wire::event_bytes(&name, &json))
                .map_err(|source| LinkError::Send {
                    event: name.clone(),
                    source,
                })?;
        }
        Ok(())
    }

    fn set_state(&self, s: LinkState) {
        *self.state.lock() = s;
    }

    fn set_lost(&mut self, why: &LinkError) {
        self.set_state(LinkState::Lost(why.to_string()));
        if self.recorded_connected != Some(false) {
            self.recorded_connected = Some(false);
            (self.sink)(Command::PartStatus {
                part: PART,
                connected: false,
                detail: format!("{why}; trying again every second"),
            });
        }
    }
}

/// The box's press command with the broker as its source.
fn from_broker(c: Command) -> Command {
    match c {
        Command::Game(crate::game::Input::Feedback { value, .. }) => {
            Command::Game(crate::game::Input::Feedback {
                value,
                source: FeedbackSource::Broker,
            })
        }
        Command::PressIgnored { value, reason, .. } => Command::PressIgnored {
            value,
            source: FeedbackSource::Broker,
            reason,
        },
        c => c,
    }
}

fn drop_connection(conn: &mut Option<Connection>) {
    if let Some(c) = conn.take() {
        let _ = c.stream.shutdown(Shutdown::Both);
    }
}

/// The time of an event as IrisTK writes it (`2026-12-15 10:00:00.123`, here in UTC).
pub(super) fn timestamp() -> String {
    let t = humantime::format_rfc3339_millis(std::time::SystemTime::now()).to_string();
    t.replacen('T', " ", 1).trim_end_matches('Z').to_string()
}
