//! What an analysis of recordings could not use, said rather than dropped: the readers' warnings, answers out
//! of range, unreadable notes lines, trials the statistics skip.

use super::analysis::Analysis;

impl Analysis {
    /// Everything the analysis could not use, one line each, so that nothing is dropped without a word: what
    /// the reader went past (files skipped, lines it could not read, sessions cut off), side
    /// files of answers that could not be read (and their lines), answers out of their item's range (counted
    /// as missing), answers to items the questionnaire does not have, notes lines that could not be read,
    /// trials with a toy their header does not have, and entropies that are not numbers.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = self.read_warnings.clone();
        out.extend(self.answer_warnings.iter().cloned());
        for (rec, answers) in self.recordings.iter().zip(&self.answers) {
            let name = rec
                .path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            for a in &answers.answers {
                match (self.questionnaire.item(&a.item), a.value) {
                    (None, _) => out.push(format!(
                        "{name}: child {} answered the item {:?}, which the questionnaire does not have: not counted",
                        a.child, a.item
                    )),
                    (Some(item), Some(v)) if !item.takes(v) => out.push(format!(
                        "{name}: child {} answered {v} to {:?}, which it cannot take: counted as missing",
                        a.child, a.item
                    )),
                    _ => {}
                }
            }
            match crate::timeline::notes::SideNotes::load(
                &crate::timeline::notes::SideNotes::path_for(&rec.path),
            ) {
                Ok(notes) => out.extend(notes.warnings),
                Err(e) => out.push(crate::files::chain(&e)),
            }
            out.extend(crate::timeline::stats::data_warnings(rec));
        }
        out
    }
}
