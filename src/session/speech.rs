//! The session's use of Kaspar's voice: a sentence said and its length, the mouth following it, and the
//! voice's warnings.

use super::*;

impl Session {
    /// How long the game waits for a sentence of this length before it goes on.
    pub(super) fn wait_for(&self, spoken: Duration) -> Duration {
        if self.config.protocol.wait_for_speech {
            spoken
        } else {
            Duration::ZERO
        }
    }

    /// Records a started sentence's clips and the voice's messages, and schedules the mouth's lip-sync steps;
    /// returns how long the sentence lasts (zero when the voice failed).
    pub(super) fn spoken(
        &mut self,
        now: Duration,
        id: u64,
        result: Result<parts::Spoken, PartError>,
        notices: &mut Vec<Notice>,
    ) -> Result<Duration, RecordError> {
        let spoken = match result {
            Ok(s) => s,
            Err(e) => {
                self.warn(now, &e)?;
                return Ok(Duration::ZERO);
            }
        };
        self.voice_warnings(now)?;
        let us = |d: Duration| now.saturating_add(d).as_micros() as u64;
        for c in &spoken.clips {
            self.record(
                now,
                EventKind::Clip {
                    id,
                    key: c.key.clone(),
                    file: c.file.clone(),
                    begin_us: us(c.start),
                    end_us: us(c.end),
                },
            )?;
        }
        if self.body.has_mouth() && !spoken.mouth.is_empty() && self.latch.is_open() {
            self.mouth_token += 1;
            let token = self.mouth_token;
            let frame = Duration::from_secs(1) / parts::ENVELOPE_HZ;
            let mut last = f32::NAN;
            for (i, &open) in spoken.mouth.iter().enumerate().step_by(self.mouth_every) {
                // only the changes the servo would show
                if (open - last).abs() >= 0.05 || (open == 0.0 && last != 0.0) {
                    last = open;
                    notices.push(Notice::After {
                        delay: frame.saturating_mul(u32::try_from(i).unwrap_or(u32::MAX)),
                        command: Command::Mouth { token, open },
                    });
                }
            }
            notices.push(Notice::After {
                delay: spoken.duration,
                command: Command::Mouth { token, open: 0.0 },
            });
        }
        Ok(spoken.duration)
    }

    pub(super) fn voice_warnings(&mut self, now: Duration) -> Result<(), RecordError> {
        for e in self.voice.take_warnings() {
            self.warn(now, &e)?;
        }
        Ok(())
    }

    pub(super) fn warn(&mut self, now: Duration, e: &PartError) -> Result<(), RecordError> {
        tracing::warn!("{e}");
        self.record(
            now,
            EventKind::Warning {
                part: e.part.clone(),
                message: e.message.clone(),
            },
        )
    }
}
