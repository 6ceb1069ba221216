//! Samples of a signal on the time grid t_k = k dt, read back at fractional delays by linear
//! interpolation: the filters of adaptive output feedback are delay lines of y and U.

/// Samples of a signal at t_k = k dt, zero before t = 0, read back at fractional sample
/// indices by linear interpolation; keeps the last `capacity` (rounded up to a power of two)
/// samples.
#[derive(Debug, Clone)]
pub(crate) struct DelayLine {
    buf: Vec<f64>,
    mask: usize,
    len: usize,
}

impl DelayLine {
    pub(crate) fn new(capacity: usize) -> Self {
        let capacity = capacity.next_power_of_two();
        Self {
            buf: vec![0.0; capacity],
            mask: capacity - 1,
            len: 0,
        }
    }

    /// Samples pushed so far.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    pub(crate) fn push(&mut self, v: f64) {
        self.buf[self.len & self.mask] = v;
        self.len += 1;
    }

    /// The sample of index `k` (held in the buffer).
    pub(crate) fn sample(&self, k: usize) -> f64 {
        self.buf[k & self.mask]
    }

    /// The signal at sample index `k − back` (`back` ≥ 0), 0 before the first sample.
    pub(crate) fn at(&self, k: usize, back: f64) -> f64 {
        self.read(k as f64 - back)
    }

    /// The signal at the fractional sample index `p`.
    #[inline]
    pub(crate) fn read(&self, p: f64) -> f64 {
        if p < 0.0 || self.len == 0 {
            return 0.0;
        }
        let newest = self.len - 1;
        let i = p as usize;
        if i >= newest {
            return self.sample(newest);
        }
        let f = p - i as f64;
        (1.0 - f) * self.buf[i & self.mask] + f * self.buf[(i + 1) & self.mask]
    }

    /// Σ_j w_j s(t_k − (back + j step) dt): a filter integral over delays that grow linearly
    /// with j; the samples before t = 0 contribute nothing.
    pub(crate) fn weighted_sum(&self, k: usize, back: f64, step: f64, w: &[f64]) -> f64 {
        let p0 = k as f64 - back;
        let mut sum = 0.0;
        for (j, wj) in w.iter().enumerate() {
            let p = p0 - j as f64 * step;
            if p < 0.0 {
                break;
            }
            sum += wj * self.read(p);
        }
        sum
    }
}
