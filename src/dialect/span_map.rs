//! Edits and the span map: a file's edits in, its rewritten text and a [`SpanMap`] out.
//!
//! In: the [`Edit`]s of one file, each a replaced range of that file (empty: an insertion) and the
//! [`Piece`]s written there, copied from a file or synthesized. Out: the rewritten text, and the
//! [`SpanMap`] that takes every byte of it back to a byte of a user's file. Rules: copied text maps
//! to its source bytes, synthesized text to the offset it stands for (its anchor); edits apply in
//! source order, and one overlapping an earlier edit is skipped (the passes make none).

use std::ops::Range;

use crate::diagnostics::{FileId, SourceDb, Span};

/// One piece of rewritten text and where it came from.
#[derive(Debug, Clone)]
struct Segment {
    out_start: usize,
    len: usize,
    file: FileId,
    /// For copied text, the source offset of `out_start`; for synthesized text, its anchor.
    orig_start: usize,
    copied: bool,
}

/// Maps byte offsets in rewritten text back to user files.
#[derive(Debug, Clone, Default)]
pub struct SpanMap {
    segments: Vec<Segment>,
}

impl SpanMap {
    /// The identity map for a file passed through unchanged.
    pub fn identity(file: FileId, len: usize) -> Self {
        SpanMap {
            segments: vec![Segment {
                out_start: 0,
                len,
                file,
                orig_start: 0,
                copied: true,
            }],
        }
    }

    fn point(&self, offset: usize) -> Option<(FileId, usize, bool)> {
        let idx = self
            .segments
            .partition_point(|s| s.out_start <= offset)
            .checked_sub(1)?;
        let s = &self.segments[idx];
        if s.copied {
            Some((
                s.file,
                s.orig_start + (offset - s.out_start).min(s.len),
                true,
            ))
        } else {
            Some((s.file, s.orig_start, false))
        }
    }

    /// Maps a range of rewritten text to the user's file. A range that starts in synthesized text
    /// maps to its anchor; one that spans files keeps only its start.
    pub fn map(&self, range: Range<usize>) -> Option<Span> {
        let (file, start, copied) = self.point(range.start)?;
        if !copied || range.end <= range.start {
            return Some(Span::new(file, start..start));
        }
        match self.point(range.end - 1) {
            Some((f2, end, true)) if f2 == file && end >= start => {
                Some(Span::new(file, start..end + 1))
            }
            _ => Some(Span::new(file, start..start)),
        }
    }
}

#[derive(Debug, Clone)]
pub(super) enum Piece {
    Synth(String),
    Copy(FileId, Range<usize>),
    /// Synthesized text standing for the bytes at this offset of a file (a constant's value
    /// written for its name).
    SynthAt(String, FileId, usize),
}

#[derive(Debug, Clone)]
pub(super) struct Edit {
    /// Replaced range of the unit's own file (empty: an insertion).
    pub(super) range: Range<usize>,
    /// Synthesized pieces map to this offset of the unit's file.
    pub(super) anchor: usize,
    pub(super) pieces: Vec<Piece>,
}

pub(super) fn apply(db: &SourceDb, file: FileId, mut edits: Vec<Edit>) -> (String, SpanMap) {
    let text = db.text(file);
    edits.sort_by_key(|e| (e.range.start, e.range.end));
    let mut out = String::with_capacity(text.len() + 256);
    let mut map = SpanMap::default();
    let copy = |out: &mut String, map: &mut SpanMap, f: FileId, r: Range<usize>| {
        if r.is_empty() {
            return;
        }
        map.segments.push(Segment {
            out_start: out.len(),
            len: r.len(),
            file: f,
            orig_start: r.start,
            copied: true,
        });
        out.push_str(&db.text(f)[r]);
    };
    let mut pos = 0;
    for e in edits {
        if e.range.start < pos {
            continue; // overlapping edits never happen by construction; skip defensively
        }
        copy(&mut out, &mut map, file, pos..e.range.start);
        for p in e.pieces {
            match p {
                Piece::Synth(s) => {
                    map.segments.push(Segment {
                        out_start: out.len(),
                        len: s.len(),
                        file,
                        orig_start: e.anchor,
                        copied: false,
                    });
                    out.push_str(&s);
                }
                Piece::Copy(f, r) => copy(&mut out, &mut map, f, r),
                Piece::SynthAt(s, f, at) => {
                    map.segments.push(Segment {
                        out_start: out.len(),
                        len: s.len(),
                        file: f,
                        orig_start: at,
                        copied: false,
                    });
                    out.push_str(&s);
                }
            }
        }
        pos = e.range.end;
    }
    copy(&mut out, &mut map, file, pos..text.len());
    (out, map)
}

pub(super) fn insert(at: usize, s: String) -> Edit {
    Edit {
        range: at..at,
        anchor: at,
        pieces: vec![Piece::Synth(s)],
    }
}
