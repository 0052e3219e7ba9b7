//! The reader thread: a volume's slices streamed through a bounded channel,
//! each classified against the isovalue off the consumer's thread.

use super::*;

/// Slices read by the reader thread, with the time spent reading.
pub(super) struct ReadSlice {
    pub(super) data: Vec<f32>,
    /// Its finite range and count of non-finite samples.
    pub(super) range: FiniteRange,
    /// `data ≥ iso` as a bit plane, when the reader was asked to classify.
    pub(super) above: Option<BitPlane>,
}

/// Runs `f` with a reader thread streaming `src`'s slices from slice `skip`
/// on (the ones before are skipped, [`SliceSource::skip_slices`]) through a
/// bounded channel; `f` receives them in order. With `classify` =
/// `Some(iso)` the reader also classifies each slice against the isovalue
/// ([`BitPlane::set_above`]) off the consumer's thread. Returns `f`'s result
/// and the read time.
pub(super) fn with_reader<T>(
    src: &mut dyn SliceSource,
    skip: usize,
    classify: Option<f32>,
    f: impl FnOnce(&mut dyn FnMut() -> Result<ReadSlice>, &dyn Fn(Vec<f32>)) -> Result<T>,
) -> Result<(T, f64)> {
    let info = src.info().clone();
    let n = info.grid.slice_len() * info.components;
    let [nx, ny, nz] = info.grid.dims;
    let (full_tx, full_rx) = crossbeam_channel::bounded::<Result<ReadSlice>>(READER_FULL);
    let (empty_tx, empty_rx) = crossbeam_channel::bounded::<Vec<f32>>(READER_SPARE);
    std::thread::scope(|scope| {
        let reader = scope.spawn(move || {
            let mut busy = Duration::ZERO;
            if skip > 0 {
                let t0 = Instant::now();
                // Untouched (no memory) unless the source reads to skip.
                let mut scratch = vec![0f32; n];
                let skipped = src.skip_slices(skip, &mut scratch);
                busy += t0.elapsed();
                if let Err(e) = skipped {
                    let _ = full_tx.send(Err(e));
                    return busy.as_secs_f64();
                }
            }
            for _ in skip.min(nz)..nz {
                let mut buf = empty_rx.try_recv().unwrap_or_else(|_| vec![0f32; n]);
                let t0 = Instant::now();
                let r = src.next_slice(&mut buf);
                busy += t0.elapsed();
                let msg = r.map(|()| {
                    let range = finite_range(&buf);
                    let above = classify.map(|iso| {
                        let mut plane = BitPlane::new(nx, ny);
                        plane.set_above(&buf, iso);
                        plane
                    });
                    ReadSlice {
                        data: buf,
                        range,
                        above,
                    }
                });
                let failed = msg.is_err();
                if full_tx.send(msg).is_err() || failed {
                    break;
                }
            }
            busy.as_secs_f64()
        });
        let mut next = || -> Result<ReadSlice> {
            full_rx
                .recv()
                .map_err(|_| Error::Other("the reader stopped early".into()))?
        };
        let give_back = |v: Vec<f32>| {
            let _ = empty_tx.try_send(v);
        };
        let out = f(&mut next, &give_back);
        drop(full_rx);
        let read = reader.join().unwrap_or(0.0);
        out.map(|o| (o, read))
    })
}
