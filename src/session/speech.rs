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
        if self.ports.body.has_mouth() && !spoken.mouth.is_empty() && self.guard.latch().is_open() {
            notices.extend(self.lips.follow(&spoken.mouth, spoken.duration));
        }
        Ok(spoken.duration)
    }

    pub(super) fn voice_warnings(&mut self, now: Duration) -> Result<(), RecordError> {
        for e in self.ports.voice.take_warnings() {
            self.warn(now, &e)?;
        }
        Ok(())
    }

    pub(super) fn warn(&mut self, now: Duration, e: &PartError) -> Result<(), RecordError> {
        tracing::warn!("{e}");
        self.record(
            now,
            EventKind::Warning {
                part: e.part.to_string(),
                message: e.message.clone(),
            },
        )
    }
}
