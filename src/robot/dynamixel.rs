//! Dynamixel Protocol 1.0 and 2.0. The host side (the real driver) is `rustypot`, a well-kept library; this
//! module adds the register writes a body needs on top of it, and the packet codec of the servo side, which no
//! library offers and which the simulated Kaspar needs to answer like real servos. The health check's read
//! (voltage, temperature and the status error byte, which carries the servo's alarms) is also done with this
//! codec, since rustypot's ping and read do not hand the error byte back. The codec follows the
//! ROBOTIS e-Manual: 1.0 `FF FF ID LEN INST P.. CHK`; 2.0 `FF FF FD 00 ID LEN_L LEN_H INST P.. CRC_L CRC_H`
//! with CRC-16 (poly 0x8005) and `FF FF FD` stuffed to `FF FF FD FD` inside the packet.

use rustypot::DynamixelProtocolHandler;
use serialport::SerialPort;

use crate::robot::body::{Protocol, ServoModel};
use crate::robot::bus::{Alarm, BusError, RawGoal, ServoBus, ServoHealth};

pub const BROADCAST: u8 = 0xFE;

pub mod inst {
    pub const PING: u8 = 0x01;
    pub const READ: u8 = 0x02;
    pub const WRITE: u8 = 0x03;
    pub const SYNC_WRITE: u8 = 0x83;
    pub const STATUS_V2: u8 = 0x55;
}

/// The 1.0 checksum: the low byte of the bitwise NOT of the sum of ID..last parameter.
pub fn checksum_v1(bytes: &[u8]) -> u8 {
    !bytes.iter().fold(0u8, |a, b| a.wrapping_add(*b))
}

/// CRC-16 of Protocol 2.0 (polynomial 0x8005, initial value 0, no reflection).
pub fn crc16(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0;
    for &b in bytes {
        crc ^= (b as u16) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x8005
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// A 1.0 packet (instruction or status: `inst` is the error byte of a status).
pub fn encode_v1(id: u8, inst: u8, params: &[u8]) -> Vec<u8> {
    let mut p = vec![0xFF, 0xFF, id, (params.len() + 2) as u8, inst];
    p.extend_from_slice(params);
    let chk = checksum_v1(&p[2..]);
    p.push(chk);
    p
}

/// Inserts the 0xFD after every `FF FF FD` of the instruction and parameters.
pub fn stuff(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len() + 4);
    for &b in body {
        out.push(b);
        let n = out.len();
        if n >= 3 && out[n - 3..] == [0xFF, 0xFF, 0xFD] {
            out.push(0xFD);
        }
    }
    out
}

/// Removes the stuffing: `FF FF FD FD` back to `FF FF FD`.
pub fn unstuff(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len());
    let mut i = 0;
    while i < body.len() {
        out.push(body[i]);
        let n = out.len();
        if n >= 3 && out[n - 3..] == [0xFF, 0xFF, 0xFD] && body.get(i + 1) == Some(&0xFD) {
            i += 1; // skip the stuffed byte
        }
        i += 1;
    }
    out
}

/// A 2.0 packet: `inst` then `params` (for a status, `params` starts with the error byte).
pub fn encode_v2(id: u8, inst: u8, params: &[u8]) -> Vec<u8> {
    let mut body = vec![inst];
    body.extend_from_slice(params);
    let body = stuff(&body);
    let len = body.len() + 2;
    let mut p = vec![0xFF, 0xFF, 0xFD, 0x00, id, len as u8, (len >> 8) as u8];
    p.extend_from_slice(&body);
    let crc = crc16(&p);
    p.push(crc as u8);
    p.push((crc >> 8) as u8);
    p
}

/// A packet as a servo reads it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    pub id: u8,
    /// Instruction (or, for a 1.0 status, the error byte).
    pub inst: u8,
    pub params: Vec<u8>,
}

/// Why bytes did not make a packet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Decode {
    /// More bytes are needed.
    Incomplete,
    /// Bytes to drop before trying again (garbage or a packet with a bad checksum).
    Skip(usize, &'static str),
}

/// Finds a 1.0 packet at the start of `buf`: the packet and how many bytes it took.
pub fn decode_v1(buf: &[u8]) -> Result<(Packet, usize), Decode> {
    let start = match buf.windows(2).position(|w| w == [0xFF, 0xFF]) {
        Some(0) => 0,
        Some(n) => return Err(Decode::Skip(n, "bytes before a header")),
        None if buf.len() > 1 => return Err(Decode::Skip(buf.len() - 1, "no header")),
        None => return Err(Decode::Incomplete),
    };
    // a third FF is a repeated header byte
    if buf.get(2) == Some(&0xFF) {
        return Err(Decode::Skip(1, "repeated header byte"));
    }
    if buf.len() < start + 4 {
        return Err(Decode::Incomplete);
    }
    let len = buf[3] as usize;
    if len < 2 {
        return Err(Decode::Skip(2, "length below 2"));
    }
    let total = 4 + len;
    if buf.len() < total {
        return Err(Decode::Incomplete);
    }
    let chk = checksum_v1(&buf[2..total - 1]);
    if chk != buf[total - 1] {
        return Err(Decode::Skip(2, "bad checksum"));
    }
    Ok((
        Packet {
            id: buf[2],
            inst: buf[4],
            params: buf[5..total - 1].to_vec(),
        },
        total,
    ))
}

/// Finds a 2.0 packet at the start of `buf`.
pub fn decode_v2(buf: &[u8]) -> Result<(Packet, usize), Decode> {
    let header = [0xFF, 0xFF, 0xFD, 0x00];
    match buf.windows(4).position(|w| w == header) {
        Some(0) => {}
        Some(n) => return Err(Decode::Skip(n, "bytes before a header")),
        None if buf.len() > 3 => return Err(Decode::Skip(buf.len() - 3, "no header")),
        None => return Err(Decode::Incomplete),
    }
    if buf.len() < 7 {
        return Err(Decode::Incomplete);
    }
    let len = buf[5] as usize | (buf[6] as usize) << 8;
    if len < 3 {
        return Err(Decode::Skip(4, "length below 3"));
    }
    let total = 7 + len;
    if buf.len() < total {
        return Err(Decode::Incomplete);
    }
    let crc = crc16(&buf[..total - 2]);
    if crc != (buf[total - 2] as u16 | (buf[total - 1] as u16) << 8) {
        return Err(Decode::Skip(4, "bad CRC"));
    }
    let body = unstuff(&buf[7..total - 2]);
    Ok((
        Packet {
            id: buf[4],
            inst: body[0],
            params: body[1..].to_vec(),
        },
        total,
    ))
}

fn le(value: i64, len: u8) -> Vec<u8> {
    (0..len).map(|i| (value >> (8 * i)) as u8).collect()
}

/// rustypot's error, keeping the operating system's error where it is one.
fn comm(e: Box<dyn std::error::Error>) -> BusError {
    match e.downcast::<std::io::Error>() {
        Ok(io) => (*io).into(),
        Err(e) => BusError::port(e.to_string()),
    }
}

/// The real Dynamixel bus: rustypot over a serial port.
pub struct DynamixelBus {
    port: Box<dyn SerialPort>,
    dph: DynamixelProtocolHandler,
    /// The model of each id (for its registers).
    models: Vec<(u8, ServoModel)>,
    v2: bool,
}

impl DynamixelBus {
    pub fn new(
        port: Box<dyn SerialPort>,
        protocol: Protocol,
        models: Vec<(u8, ServoModel)>,
    ) -> Self {
        let dph = match protocol {
            Protocol::Dynamixel2 => DynamixelProtocolHandler::v2(),
            _ => DynamixelProtocolHandler::v1(),
        };
        Self {
            port,
            dph,
            models,
            v2: protocol == Protocol::Dynamixel2,
        }
    }

    fn model(&self, id: u8) -> Result<ServoModel, BusError> {
        self.models
            .iter()
            .find(|(i, _)| *i == id)
            .map(|(_, m)| *m)
            .ok_or(BusError::UnknownServo(id))
    }
}

impl DynamixelBus {
    /// One instruction and its status packet, written and parsed here rather than through rustypot, whose
    /// ping and read keep the status packet's error byte (the servo's alarms) to themselves. Returns the
    /// status's error byte and parameters.
    fn exchange(
        &mut self,
        id: u8,
        instruction: u8,
        params: &[u8],
        answer_len: usize,
    ) -> Result<(u8, Vec<u8>), BusError> {
        let v2 = self.v2;
        let packet = if v2 {
            encode_v2(id, instruction, params)
        } else {
            encode_v1(id, instruction, params)
        };
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.port
            .write_all(&packet)
            .and_then(|()| self.port.flush())
            .map_err(BusError::from)?;
        let mut buf = Vec::new();
        let mut chunk = [0u8; 64];
        loop {
            let decoded = if v2 { decode_v2(&buf) } else { decode_v1(&buf) };
            match decoded {
                Ok((p, used)) => {
                    // an adapter that echoes what it sends (some half-duplex circuits do, and a port looped
                    // back does) hands back the request itself: that is no servo answering
                    let echo = buf[..used] == packet[..];
                    buf.drain(..used);
                    // a status from the servo asked, with as many parameters as asked for (the 2.0 status
                    // has its error byte among them)
                    let params = p.params.len().saturating_sub(usize::from(v2));
                    if p.id != id
                        || echo
                        || (v2 && p.inst != inst::STATUS_V2)
                        || (v2 && p.params.is_empty())
                        || params != answer_len
                    {
                        continue;
                    }
                    return Ok(if v2 {
                        // the status instruction, then the error byte first among the parameters
                        let err = p.params.first().copied().unwrap_or(0);
                        (err, p.params.get(1..).unwrap_or_default().to_vec())
                    } else {
                        // in 1.0 the error byte sits where an instruction would
                        (p.inst, p.params)
                    });
                }
                Err(Decode::Skip(n, _)) => {
                    buf.drain(..n);
                }
                Err(Decode::Incomplete) => match self.port.read(&mut chunk) {
                    Ok(0) => return Err(BusError::port("the port closed")),
                    Ok(n) => buf.extend_from_slice(&chunk[..n]),
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                        return Err(BusError::NoAnswer(id, "timed out".into()));
                    }
                    Err(e) => return Err(e.into()),
                },
            }
        }
    }
}

impl ServoBus for DynamixelBus {
    fn health(&mut self, id: u8) -> Result<ServoHealth, BusError> {
        let regs = self
            .model(id)?
            .dxl_registers()
            .ok_or(BusError::UnknownServo(id))?;
        let v2 = self.v2;
        let (addr, len) = regs.voltage_temperature;
        let read = if v2 {
            vec![addr, 0, len, 0]
        } else {
            vec![addr, len]
        };
        let (err, data) = self.exchange(id, inst::READ, &read, len as usize)?;
        let (voltage, temperature) = match (v2, data.as_slice()) {
            (false, [v, t, ..]) => (Some(*v as f64 / 10.0), Some(*t as f64)),
            (true, [v0, v1, t, ..]) => (
                Some(u16::from_le_bytes([*v0, *v1]) as f64 / 10.0),
                Some(*t as f64),
            ),
            _ => (None, None),
        };
        let alarms = match (v2, regs.hardware_error) {
            // the alert bit: the hardware error status says which
            (true, Some(hw)) if err & 0x80 != 0 => {
                let (_, bits) = self.exchange(id, inst::READ, &[hw, 0, 1, 0], 1)?;
                Alarm::from_dxl_bits(bits.first().copied().unwrap_or(0))
            }
            (true, _) => Vec::new(),
            (false, _) => Alarm::from_dxl_bits(err),
        };
        Ok(ServoHealth {
            alarms,
            temperature_c: temperature,
            voltage_v: voltage,
        })
    }

    /// A ping answered by a status packet from the servo asked (its id, a valid length and checksum, and not
    /// the request echoed back).
    fn ping(&mut self, id: u8) -> Result<bool, BusError> {
        // a 2.0 ping's status carries the model number and firmware version
        let answer = if self.v2 { 3 } else { 0 };
        match self.exchange(id, inst::PING, &[], answer) {
            Ok(_) => Ok(true),
            Err(BusError::NoAnswer(..)) => Ok(false),
            Err(e) => Err(e),
        }
    }

    fn read_position(&mut self, id: u8) -> Result<i32, BusError> {
        let regs = self
            .model(id)?
            .dxl_registers()
            .ok_or(BusError::UnknownServo(id))?;
        let (addr, len) = regs.present_position;
        let read = if self.v2 {
            vec![addr, 0, len, 0]
        } else {
            vec![addr, len]
        };
        let (_, bytes) = self.exchange(id, inst::READ, &read, len as usize)?;
        if bytes.len() != len as usize {
            return Err(BusError::NoAnswer(
                id,
                format!("{} bytes of position, {len} asked", bytes.len()),
            ));
        }
        let mut v: i64 = 0;
        for (i, b) in bytes.iter().enumerate() {
            v |= (*b as i64) << (8 * i);
        }
        if len == 4 {
            v = v as i32 as i64;
        }
        Ok(v as i32)
    }

    fn write_goals(&mut self, goals: &[RawGoal]) -> Result<(), BusError> {
        if goals.is_empty() {
            return Ok(());
        }
        // one sync write per model family: speed and goal in the same packet where they are adjacent
        let mut families: Vec<(crate::robot::body::DxlRegisters, Vec<&RawGoal>)> = Vec::new();
        for g in goals {
            let regs = self
                .model(g.id)?
                .dxl_registers()
                .ok_or(BusError::UnknownServo(g.id))?;
            match families.iter_mut().find(|(r, _)| *r == regs) {
                Some((_, list)) => list.push(g),
                None => families.push((regs, vec![g])),
            }
        }
        for (regs, list) in families {
            let ids: Vec<u8> = list.iter().map(|g| g.id).collect();
            let (ga, gl) = regs.goal_position;
            let (sa, sl) = regs.moving_speed;
            let (addr, data): (u8, Vec<Vec<u8>>) = if sa + sl == ga {
                // X series: profile velocity, then goal position
                (
                    sa,
                    list.iter()
                        .map(|g| [le(g.speed as i64, sl), le(g.position as i64, gl)].concat())
                        .collect(),
                )
            } else {
                // AX/MX: goal position, then moving speed
                (
                    ga,
                    list.iter()
                        .map(|g| [le(g.position as i64, gl), le(g.speed as i64, sl)].concat())
                        .collect(),
                )
            };
            self.dph
                .sync_write(self.port.as_mut(), &ids, addr, &data)
                .map_err(comm)?;
        }
        Ok(())
    }

    fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
        let mut by_addr: Vec<(u8, Vec<u8>)> = Vec::new();
        for &id in ids {
            let (addr, _) = self
                .model(id)?
                .dxl_registers()
                .ok_or(BusError::UnknownServo(id))?
                .torque_enable;
            match by_addr.iter_mut().find(|(a, _)| *a == addr) {
                Some((_, l)) => l.push(id),
                None => by_addr.push((addr, vec![id])),
            }
        }
        for (addr, ids) in by_addr {
            let data = vec![vec![on as u8]; ids.len()];
            self.dph
                .sync_write(self.port.as_mut(), &ids, addr, &data)
                .map_err(comm)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::hex;

    // Examples of the ROBOTIS e-Manual, Protocol 1.0
    #[test]
    fn v1_ping_and_status() {
        assert_eq!(encode_v1(1, inst::PING, &[]), hex("FF FF 01 02 01 FB"));
        assert_eq!(encode_v1(1, 0x00, &[]), hex("FF FF 01 02 00 FC"));
    }

    #[test]
    fn v1_read_and_status() {
        // read the internal temperature (address 0x2B, 1 byte) of id 1, and its answer 0x20 (32 degrees)
        assert_eq!(
            encode_v1(1, inst::READ, &[0x2B, 0x01]),
            hex("FF FF 01 04 02 2B 01 CC")
        );
        assert_eq!(encode_v1(1, 0x00, &[0x20]), hex("FF FF 01 03 00 20 DB"));
        let (p, n) = decode_v1(&hex("FF FF 01 03 00 20 DB")).unwrap();
        assert_eq!((p.id, p.inst, p.params, n), (1, 0, vec![0x20], 7));
    }

    #[test]
    fn v1_write_broadcast() {
        // set the id of whatever servo is connected to 1
        assert_eq!(
            encode_v1(BROADCAST, inst::WRITE, &[0x03, 0x01]),
            hex("FF FF FE 04 03 03 01 F6")
        );
    }

    #[test]
    fn v1_sync_write() {
        // goal position and moving speed of ids 0..3 in one packet (the AX-12 manual's example)
        let params = hex("1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03");
        assert_eq!(
            encode_v1(BROADCAST, inst::SYNC_WRITE, &params),
            hex(
                "FF FF FE 18 83 1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03 12"
            )
        );
    }

    #[test]
    fn v1_decoder_resyncs() {
        let mut bytes = hex("00 13 FF");
        bytes.extend(hex("FF FF 01 02 01 FB"));
        assert!(matches!(decode_v1(&bytes), Err(Decode::Skip(2, _))));
        assert!(matches!(decode_v1(&bytes[2..]), Err(Decode::Skip(1, _))));
        assert_eq!(decode_v1(&bytes[3..]).unwrap().0.inst, inst::PING);
        assert!(matches!(
            decode_v1(&hex("FF FF 01 02 01 FC")),
            Err(Decode::Skip(2, "bad checksum"))
        ));
        assert!(matches!(
            decode_v1(&hex("FF FF 01 04 02")),
            Err(Decode::Incomplete)
        ));
    }

    // Examples of the ROBOTIS e-Manual, Protocol 2.0
    #[test]
    fn v2_ping_and_status() {
        assert_eq!(
            encode_v2(1, inst::PING, &[]),
            hex("FF FF FD 00 01 03 00 01 19 4E")
        );
        // status: no error, model number 1030 (0x0406), firmware 0x26
        assert_eq!(
            encode_v2(1, inst::STATUS_V2, &hex("00 06 04 26")),
            hex("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")
        );
    }

    #[test]
    fn v2_read_write_and_status() {
        // read present position (132, 4 bytes) of id 1; the answer 166
        assert_eq!(
            encode_v2(1, inst::READ, &hex("84 00 04 00")),
            hex("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")
        );
        assert_eq!(
            encode_v2(1, inst::STATUS_V2, &hex("00 A6 00 00 00")),
            hex("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")
        );
        // write goal position (116) 512 to id 1, and its empty status
        assert_eq!(
            encode_v2(1, inst::WRITE, &hex("74 00 00 02 00 00")),
            hex("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")
        );
        assert_eq!(
            encode_v2(1, inst::STATUS_V2, &hex("00")),
            hex("FF FF FD 00 01 04 00 55 00 A1 0C")
        );
        let (p, n) = decode_v2(&hex("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")).unwrap();
        assert_eq!((p.id, p.inst, n), (1, inst::WRITE, 16));
        assert_eq!(p.params, hex("74 00 00 02 00 00"));
    }

    #[test]
    fn v2_sync_write() {
        // goal position 150 to id 1 and 170 to id 2
        assert_eq!(
            encode_v2(
                BROADCAST,
                inst::SYNC_WRITE,
                &hex("74 00 04 00 01 96 00 00 00 02 AA 00 00 00")
            ),
            hex("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87")
        );
    }

    #[test]
    fn v2_byte_stuffing() {
        // a write whose data holds FF FF FD: one FD is added, the length counts it, the CRC covers it
        let params = hex("74 00 FF FF FD 00");
        let p = encode_v2(1, inst::WRITE, &params);
        assert_eq!(&p[..7], &hex("FF FF FD 00 01 0A 00")[..]);
        assert_eq!(&p[7..14], &hex("03 74 00 FF FF FD FD")[..]);
        assert_eq!(p.len(), 7 + 10);
        let crc = crc16(&p[..p.len() - 2]);
        assert_eq!(p[p.len() - 2..], [crc as u8, (crc >> 8) as u8]);
        let (back, n) = decode_v2(&p).unwrap();
        assert_eq!(back.params, params);
        assert_eq!(n, p.len());
        assert_eq!(
            unstuff(&stuff(&hex("FF FF FD FF FF FD 01"))),
            hex("FF FF FD FF FF FD 01")
        );
        assert_eq!(stuff(&hex("FF FF FD")), hex("FF FF FD FD"));
    }
}
