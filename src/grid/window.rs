//! [`SliceWindow`]: the ring buffer of consecutive z-slices a stage slides along z.
//!
//! A stage whose stencil reaches `r` slices either side of slice z keeps a window
//! of `2r+1` slices; when it moves on to z+1 the oldest slice is overwritten by
//! the newest, so memory is `capacity × slice area` whatever the depth.
//!
//! **Boundary rule.** Slices outside the grid (z < 0 or z ≥ nz) do not exist:
//! [`SliceWindow::get`] returns `None` for them and the stage decides what its
//! stencil does there (central differences fall back to one-sided differences;
//! AngleTest and ScalarTest skip neighbours that are off the grid).
//! [`SliceWindow::get_clamped`] offers the other common rule, replicating the
//! first or last slice, for stencils that want it.
//!
//! ```text
//!   z:        0   1   2   3   4   5   6 ...
//!   window:          [2   3   4   5   6]      capacity 5, first() = 2
//!   ring slot:        2   3   4   0   1       slot = z mod capacity
//! ```

use super::SliceSource;
use crate::error::Result;
use std::ops::Range;

/// A ring buffer holding up to `capacity` consecutive z-slices of a volume.
pub struct SliceWindow<T> {
    slice_len: usize,
    capacity: usize,
    nz: usize,
    /// z of the oldest slice held.
    first: usize,
    /// Number of slices held.
    count: usize,
    /// One buffer per ring slot (slot = z mod capacity), so that a slice can
    /// be handed in and the evicted buffer handed back without a copy.
    slots: Vec<Vec<T>>,
}

impl<T: Copy + Default> SliceWindow<T> {
    /// An empty window of `capacity` slices of `slice_len` samples over a volume of
    /// depth `nz`.
    pub fn new(slice_len: usize, capacity: usize, nz: usize) -> Self {
        assert!(capacity > 0, "a window holds at least one slice");
        SliceWindow {
            slice_len,
            capacity,
            nz,
            first: 0,
            count: 0,
            slots: (0..capacity)
                .map(|_| vec![T::default(); slice_len])
                .collect(),
        }
    }

    /// Samples per slice.
    pub fn slice_len(&self) -> usize {
        self.slice_len
    }

    /// Maximum number of slices held.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Depth of the whole volume.
    pub fn depth(&self) -> usize {
        self.nz
    }

    /// The z range currently held.
    pub fn range(&self) -> Range<usize> {
        self.first..self.first + self.count
    }

    /// The z of the next slice [`SliceWindow::push_with`] will add.
    pub fn next_z(&self) -> usize {
        self.first + self.count
    }

    /// True when every slice of the volume has been pushed.
    pub fn is_complete(&self) -> bool {
        self.next_z() >= self.nz
    }

    /// Adds slice `next_z()`, filled in place by `fill`, evicting the oldest
    /// slice if the window is full. The buffer handed to `fill` holds stale data.
    pub fn push_with(&mut self, fill: impl FnOnce(&mut [T]) -> Result<()>) -> Result<()> {
        assert!(!self.is_complete(), "pushed past the last slice");
        let z = self.next_z();
        fill(&mut self.slots[z % self.capacity])?;
        self.advance();
        Ok(())
    }

    /// Counts slice `next_z()` as added, evicting the oldest if full.
    fn advance(&mut self) {
        if self.count == self.capacity {
            self.first += 1;
        } else {
            self.count += 1;
        }
    }

    /// Adds `slice` (`slice_len` samples) as slice `next_z()` without copying
    /// it, and returns the buffer of the slot it took (the evicted slice, or a
    /// fresh one), for the producer to fill next. Panics on a wrong length,
    /// as [`SliceWindow::push`] does.
    pub fn push_owned(&mut self, slice: Vec<T>) -> Vec<T> {
        assert!(!self.is_complete(), "pushed past the last slice");
        assert_eq!(slice.len(), self.slice_len, "slice of the wrong length");
        let slot = self.next_z() % self.capacity;
        let old = std::mem::replace(&mut self.slots[slot], slice);
        self.advance();
        old
    }

    /// Adds a copy of `slice` as slice `next_z()`.
    pub fn push(&mut self, slice: &[T]) {
        self.push_with(|buf| {
            buf.copy_from_slice(slice);
            Ok(())
        })
        .expect("copying never fails");
    }

    /// Slice z, or `None` if z is off the grid. Panics if z is on the grid but
    /// not (or no longer) held: that is a bug in the stage, not bad input.
    #[inline]
    pub fn get(&self, z: isize) -> Option<&[T]> {
        if z < 0 || z as usize >= self.nz {
            return None;
        }
        let z = z as usize;
        assert!(
            self.range().contains(&z),
            "slice {z} is not in the window {:?}",
            self.range()
        );
        Some(&self.slots[z % self.capacity])
    }

    /// Slice z with z clamped into the grid: the first slice stands for every
    /// z < 0 and the last for every z ≥ nz.
    pub fn get_clamped(&self, z: isize) -> &[T] {
        let zc = z.clamp(0, self.nz as isize - 1);
        self.get(zc).expect("clamped z is on the grid")
    }
}

impl SliceWindow<f32> {
    /// Reads slices from `src` until slice `z` is held (or the volume ends).
    pub fn fill_to(&mut self, z: usize, src: &mut dyn SliceSource) -> Result<()> {
        while self.next_z() <= z && !self.is_complete() {
            self.push_with(|buf| src.next_slice(buf))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_keeps_the_last_capacity_slices() {
        let mut w = SliceWindow::<u32>::new(2, 3, 10);
        for z in 0..5u32 {
            w.push(&[z, z + 100]);
        }
        assert_eq!(w.range(), 2..5);
        assert_eq!(w.get(3), Some(&[3u32, 103][..]));
        assert_eq!(w.get(-1), None);
        assert_eq!(w.get(10), None);
    }

    #[test]
    fn owned_pushes_hand_back_the_evicted_buffer() {
        let mut w = SliceWindow::<u32>::new(2, 2, 10);
        for z in 0..5u32 {
            let old = w.push_owned(vec![z, z + 100]);
            assert_eq!(old.len(), 2);
            if z >= 2 {
                assert_eq!(old, vec![z - 2, z + 98]);
            }
        }
        assert_eq!(w.range(), 3..5);
        assert_eq!(w.get(4), Some(&[4u32, 104][..]));
    }

    #[test]
    fn clamped_access_replicates_the_edge_slices() {
        let mut w = SliceWindow::<u32>::new(1, 3, 3);
        for z in 0..3u32 {
            w.push(&[z]);
        }
        assert_eq!(w.get_clamped(-2), &[0]);
        assert_eq!(w.get_clamped(7), &[2]);
    }

    #[test]
    #[should_panic]
    fn evicted_slices_are_a_bug_to_ask_for() {
        let mut w = SliceWindow::<u32>::new(1, 2, 5);
        for z in 0..4u32 {
            w.push(&[z]);
        }
        let _ = w.get(0);
    }
}
