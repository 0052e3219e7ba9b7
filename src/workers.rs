//! Scoped worker threads for the steps that split their input into a few
//! independent parts outside the rayon pool (FINDSHARP's triangle batches and
//! partitions, corner completion): one place that spawns, joins and keeps the
//! results in input order.

/// Runs `f` on every part, each on its own scoped thread when there are two
/// or more, and returns the results in the parts' order, so the outcome does
/// not depend on thread timing. A worker's panic is resumed on the caller, as
/// if the work had run serially.
pub(crate) fn run_parts<P: Send, R: Send>(parts: Vec<P>, f: impl Fn(P) -> R + Sync) -> Vec<R> {
    if parts.len() <= 1 {
        return parts.into_iter().map(f).collect();
    }
    let f = &f;
    std::thread::scope(|scope| {
        let workers: Vec<_> = parts
            .into_iter()
            .map(|p| scope.spawn(move || f(p)))
            .collect();
        workers
            .into_iter()
            .map(|w| w.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_keep_the_order_of_the_parts() {
        let parts: Vec<u64> = (0..7).collect();
        let out = run_parts(parts, |p| {
            std::thread::sleep(std::time::Duration::from_millis(7 - p));
            p * p
        });
        assert_eq!(out, vec![0, 1, 4, 9, 16, 25, 36]);
        assert_eq!(run_parts(Vec::<u8>::new(), |p| p), Vec::<u8>::new());
    }
}
