//! What a render's moving shapes overwrite in the still layer's frame, saved as they draw (the
//! rasterizer hands over each row's span before writing it) so that the next render puts the layer
//! back by copying just those pixels, instead of keeping a second frame per eye.

use super::frame::Frame;

/// Disjoint intervals kept per row; past this, the two closest merge (the columns between them,
/// not written yet, are saved as they are). Two instruments and a carried object need three.
const INTERVALS_PER_ROW: usize = 4;

/// The saved pixels of one frame.
#[derive(Debug, Default, Clone, PartialEq)]
pub(crate) struct Undo {
    /// Per row, its saved columns as sorted, disjoint `[first, last]` intervals.
    rows: Vec<Intervals>,
    saved: Saved,
}

/// Up to `INTERVALS_PER_ROW` sorted, disjoint, non-adjacent column intervals.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
struct Intervals {
    len: usize,
    at: [[u32; 2]; INTERVALS_PER_ROW + 1],
}

/// Saved runs, `(row, first column, length)`, disjoint, with their pixels in run order.
#[derive(Debug, Default, Clone, PartialEq)]
struct Saved {
    runs: Vec<(u32, u32, u32)>,
    bgr: Vec<u8>,
    inv_depth: Vec<f32>,
    shape_index: Vec<u32>,
}

impl Saved {
    fn push(&mut self, frame: &Frame, row: usize, first: u32, last: u32) {
        let start = row * frame.width as usize + first as usize;
        let end = start + (last - first) as usize + 1;
        self.bgr.extend_from_slice(&frame.bgr[3 * start..3 * end]);
        self.inv_depth
            .extend_from_slice(&frame.inv_depth[start..end]);
        self.shape_index
            .extend_from_slice(&frame.shape_index[start..end]);
        self.runs.push((row as u32, first, last - first + 1));
    }
}

impl Undo {
    /// Nothing saved, for a frame of `rows` rows.
    pub(crate) fn reset(&mut self, rows: usize) {
        self.rows.clear();
        self.rows.resize(rows, Intervals::default());
        let s = &mut self.saved;
        s.runs.clear();
        s.bgr.clear();
        s.inv_depth.clear();
        s.shape_index.clear();
    }

    /// Saves the columns `first..=last` of `row` of `frame` that are not saved yet; called before
    /// they may be written.
    pub(crate) fn save(&mut self, frame: &Frame, row: usize, first: u32, last: u32) {
        let intervals = &mut self.rows[row];
        // The parts of the span outside every saved interval.
        let mut x = first;
        for &[lo, hi] in &intervals.at[..intervals.len] {
            if hi < x {
                continue;
            }
            if lo > last {
                break;
            }
            if lo > x {
                self.saved.push(frame, row, x, lo - 1);
            }
            x = hi + 1;
            if x > last {
                break;
            }
        }
        if x <= last {
            self.saved.push(frame, row, x, last);
        }
        intervals.insert(first, last);
        if intervals.len > INTERVALS_PER_ROW {
            // Merge the closest two; the columns between them were never written: save them.
            let gaps = intervals.at[..intervals.len]
                .windows(2)
                .map(|w| w[1][0] - w[0][1]);
            let i = (0..intervals.len - 1)
                .zip(gaps)
                .min_by_key(|&(_, gap)| gap)
                .map(|(i, _)| i)
                .expect("two intervals");
            let [a, b] = [intervals.at[i], intervals.at[i + 1]];
            self.saved.push(frame, row, a[1] + 1, b[0] - 1);
            intervals.at[i] = [a[0], b[1]];
            intervals.at.copy_within(i + 2..intervals.len, i + 1);
            intervals.len -= 1;
        }
    }

    /// Puts every saved pixel back into `frame` (the frame they were saved from), then forgets them.
    pub(crate) fn restore(&mut self, frame: &mut Frame) {
        let s = &self.saved;
        let mut at = 0;
        for &(row, first, len) in &s.runs {
            let start = row as usize * frame.width as usize + first as usize;
            let (end, len) = (start + len as usize, len as usize);
            frame.bgr[3 * start..3 * end].copy_from_slice(&s.bgr[3 * at..3 * (at + len)]);
            frame.inv_depth[start..end].copy_from_slice(&s.inv_depth[at..at + len]);
            frame.shape_index[start..end].copy_from_slice(&s.shape_index[at..at + len]);
            at += len;
        }
        let rows = self.rows.len();
        self.reset(rows);
    }
}

impl Intervals {
    /// Adds `[first, last]`, merging it with the intervals it overlaps or touches (may leave one
    /// interval more than `INTERVALS_PER_ROW`).
    fn insert(&mut self, first: u32, last: u32) {
        let (mut lo, mut hi) = (first, last);
        let mut kept = [[0; 2]; INTERVALS_PER_ROW + 1];
        let mut n = 0;
        let mut placed = false;
        for &[a, b] in &self.at[..self.len] {
            if b.saturating_add(1) < lo {
                kept[n] = [a, b];
                n += 1;
            } else if a > hi.saturating_add(1) {
                if !placed {
                    kept[n] = [lo, hi];
                    n += 1;
                    placed = true;
                }
                kept[n] = [a, b];
                n += 1;
            } else {
                lo = lo.min(a);
                hi = hi.max(b);
            }
        }
        if !placed {
            kept[n] = [lo, hi];
            n += 1;
        }
        self.at = kept;
        self.len = n;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_saved_before_writing_are_restored_exactly() {
        let mut frame = Frame::new(40, 3, [1, 2, 3]);
        for (i, b) in frame.bgr.iter_mut().enumerate() {
            *b = i as u8;
        }
        let original = frame.clone();
        let mut undo = Undo::default();
        undo.reset(3);
        // Overlapping, touching and disjoint spans; more intervals on row 1 than it keeps.
        let spans = [
            (1, 2, 4),
            (1, 3, 6),
            (1, 0, 1),
            (2, 5, 5),
            (1, 10, 11),
            (1, 20, 22),
            (1, 30, 31),
            (1, 35, 36),
            (1, 12, 12),
            (1, 2, 3),
        ];
        for (row, first, last) in spans {
            undo.save(&frame, row, first, last);
            for x in first..=last {
                let i = row * 40 + x as usize;
                frame.bgr[3 * i] = 200;
                frame.inv_depth[i] = 7.0;
                frame.shape_index[i] = 9;
            }
            let intervals = &undo.rows[row];
            assert!(intervals.len <= INTERVALS_PER_ROW);
            assert!(intervals.at[..intervals.len]
                .windows(2)
                .all(|w| w[0][1] + 1 < w[1][0]));
        }
        // Every pixel saved once: the runs are disjoint.
        let saved: u32 = undo.saved.runs.iter().map(|r| r.2).sum();
        let mut columns: Vec<(u32, u32)> = undo
            .saved
            .runs
            .iter()
            .flat_map(|&(row, first, len)| (first..first + len).map(move |x| (row, x)))
            .collect();
        columns.sort();
        columns.dedup();
        assert_eq!(columns.len() as u32, saved);
        assert_ne!(frame, original);
        undo.restore(&mut frame);
        assert_eq!(frame, original);
        assert!(undo.saved.runs.is_empty() && undo.rows.iter().all(|r| r.len == 0));
    }
}
