//! Type-2 Chebyshev segments (SPK type 2 positions, binary PCK type 2 Euler angles).
//!
//! A segment is N records of equal length INTLEN starting at INIT; each record holds its
//! midpoint, its half-length and `ncoef` coefficients for each of three components. The last
//! four words of the array are INIT, INTLEN, RSIZE, N.

use super::daf::DafError;

#[derive(Clone, Debug)]
pub struct ChebyshevSegment {
    /// Coverage from the segment summary, TDB seconds past J2000.
    pub start_s: f64,
    pub end_s: f64,
    pub init_s: f64,
    pub interval_s: f64,
    pub record_words: usize,
    pub n_records: usize,
    pub n_coefficients: usize,
    /// All records, back to back.
    pub records: Vec<f64>,
}

impl ChebyshevSegment {
    /// Builds a segment from its DAF array (records followed by the four directory words).
    pub fn from_array(start_s: f64, end_s: f64, words: Vec<f64>) -> Result<Self, DafError> {
        if words.len() < 4 {
            return Err(DafError::Malformed("type-2 segment shorter than its directory".into()));
        }
        let dir = &words[words.len() - 4..];
        let (init_s, interval_s, rsize, n) = (dir[0], dir[1], dir[2], dir[3]);
        let valid = interval_s > 0.0
            && rsize >= 5.0
            && rsize.fract() == 0.0
            && n >= 1.0
            && n.fract() == 0.0
            && ((rsize as usize - 2) % 3 == 0);
        if !valid {
            return Err(DafError::Malformed(format!(
                "type-2 directory INIT={init_s} INTLEN={interval_s} RSIZE={rsize} N={n}"
            )));
        }
        let record_words = rsize as usize;
        let n_records = n as usize;
        if record_words * n_records + 4 != words.len() {
            return Err(DafError::Malformed(format!(
                "type-2 segment has {} words, directory says {}×{}+4",
                words.len(),
                n_records,
                record_words
            )));
        }
        let mut records = words;
        records.truncate(record_words * n_records);
        Ok(Self {
            start_s,
            end_s,
            init_s,
            interval_s,
            record_words,
            n_records,
            n_coefficients: (record_words - 2) / 3,
            records,
        })
    }

    pub fn covers(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s <= self.end_s
    }

    #[inline]
    fn record(&self, t_s: f64) -> &[f64] {
        // Truncation equals floor for the non-negative offsets that matter (negative ones clamp
        // to record 0), and avoids a libm call on CPUs without SSE4.1 `roundsd`. The last
        // record also serves its own end point.
        let offset = (t_s - self.init_s) / self.interval_s;
        let idx = if offset < 0.0 { 0 } else { (offset as usize).min(self.n_records - 1) };
        &self.records[idx * self.record_words..(idx + 1) * self.record_words]
    }

    /// The three components at `t_s` (caller has checked coverage).
    ///
    /// The basis T_k(x) is computed once and shared by the three components. Record lengths
    /// used by the DE kernels get a monomorphised, fully unrolled evaluation (this query is the
    /// propagator's hot path); any other length takes Clenshaw's recurrence.
    #[inline]
    pub fn value(&self, t_s: f64) -> [f64; 3] {
        let rec = self.record(t_s);
        let x = (t_s - rec[0]) / rec[1];
        let c = &rec[2..];
        match self.n_coefficients {
            10 => unrolled::<10>(c, x),
            11 => unrolled::<11>(c, x),
            12 => unrolled::<12>(c, x),
            13 => unrolled::<13>(c, x),
            14 => unrolled::<14>(c, x),
            15 => unrolled::<15>(c, x),
            18 => unrolled::<18>(c, x),
            n => {
                let (cx, rest) = c.split_at(n);
                let (cy, cz) = rest.split_at(n);
                [clenshaw(cx, x), clenshaw(cy, x), clenshaw(&cz[..n], x)]
            }
        }
    }

    /// Components and their time derivatives (per second) at `t_s`.
    #[inline]
    pub fn value_and_rate(&self, t_s: f64) -> ([f64; 3], [f64; 3]) {
        let rec = self.record(t_s);
        let radius = rec[1];
        let x = (t_s - rec[0]) / radius;
        let n = self.n_coefficients;
        let (cx, rest) = rec[2..].split_at(n);
        let (cy, cz) = rest.split_at(n);
        let cz = &cz[..n];
        let mut p = [0.0f64; 3];
        let mut dp = [0.0f64; 3];
        // T_k and T_k' by the three-term recurrences: T_{k+1} = 2x T_k − T_{k−1},
        // T'_{k+1} = 2 T_k + 2x T'_k − T'_{k−1}.
        let (mut t_prev, mut t_cur) = (1.0, x);
        let (mut d_prev, mut d_cur) = (0.0, 1.0);
        for (j, c) in [cx, cy, cz].into_iter().enumerate() {
            p[j] = c[0];
            if n > 1 {
                p[j] += c[1] * x;
                dp[j] += c[1];
            }
        }
        for k in 2..n {
            let t_next = 2.0 * x * t_cur - t_prev;
            let d_next = 2.0 * t_cur + 2.0 * x * d_cur - d_prev;
            p[0] += cx[k] * t_next;
            p[1] += cy[k] * t_next;
            p[2] += cz[k] * t_next;
            dp[0] += cx[k] * d_next;
            dp[1] += cy[k] * d_next;
            dp[2] += cz[k] * d_next;
            t_prev = t_cur;
            t_cur = t_next;
            d_prev = d_cur;
            d_cur = d_next;
        }
        for d in dp.iter_mut() {
            *d /= radius;
        }
        (p, dp)
    }

    /// `self − other` as one segment, when both have the same records (start, length, and each
    /// record's midpoint and radius): then the difference of two bodies' positions costs one
    /// evaluation instead of two. Shorter coefficient lists are padded with zeros. Results agree
    /// with subtracting two evaluations to rounding (≈1e-16 relative).
    pub fn difference(&self, other: &ChebyshevSegment) -> Option<ChebyshevSegment> {
        if self.init_s != other.init_s || self.interval_s != other.interval_s || self.n_records != other.n_records {
            return None;
        }
        let n = self.n_coefficients.max(other.n_coefficients);
        let record_words = 2 + 3 * n;
        let mut records = Vec::with_capacity(record_words * self.n_records);
        for r in 0..self.n_records {
            let a = &self.records[r * self.record_words..(r + 1) * self.record_words];
            let b = &other.records[r * other.record_words..(r + 1) * other.record_words];
            if a[0] != b[0] || a[1] != b[1] {
                return None;
            }
            records.extend_from_slice(&a[..2]);
            for j in 0..3 {
                for k in 0..n {
                    let ca = if k < self.n_coefficients { a[2 + j * self.n_coefficients + k] } else { 0.0 };
                    let cb = if k < other.n_coefficients { b[2 + j * other.n_coefficients + k] } else { 0.0 };
                    records.push(ca - cb);
                }
            }
        }
        Some(ChebyshevSegment {
            start_s: self.start_s.max(other.start_s),
            end_s: self.end_s.min(other.end_s),
            init_s: self.init_s,
            interval_s: self.interval_s,
            record_words,
            n_records: self.n_records,
            n_coefficients: n,
            records,
        })
    }

    /// The records overlapping `[from_s, to_s]`, as a new segment array (records + directory)
    /// with its coverage. Coefficients are copied bit for bit.
    pub fn subset(&self, from_s: f64, to_s: f64) -> Option<(f64, f64, Vec<f64>)> {
        let lo = from_s.max(self.start_s);
        let hi = to_s.min(self.end_s);
        if lo > hi {
            return None;
        }
        let first = (((lo - self.init_s) / self.interval_s).floor().max(0.0) as usize).min(self.n_records - 1);
        let last = (((hi - self.init_s) / self.interval_s).floor().max(0.0) as usize).min(self.n_records - 1);
        let mut words = self.records[first * self.record_words..(last + 1) * self.record_words].to_vec();
        let init = self.init_s + first as f64 * self.interval_s;
        let n = last - first + 1;
        words.extend_from_slice(&[init, self.interval_s, self.record_words as f64, n as f64]);
        let start = init.max(self.start_s);
        let end = (init + n as f64 * self.interval_s).min(self.end_s);
        Some((start, end, words))
    }
}

/// Three components of N coefficients each, from one shared basis T_0 … T_{N−1}.
#[inline(always)]
fn unrolled<const N: usize>(c: &[f64], x: f64) -> [f64; 3] {
    let (Some(cx), Some(cy), Some(cz)) = (
        c.get(..N).and_then(|s| <&[f64; N]>::try_from(s).ok()),
        c.get(N..2 * N).and_then(|s| <&[f64; N]>::try_from(s).ok()),
        c.get(2 * N..3 * N).and_then(|s| <&[f64; N]>::try_from(s).ok()),
    ) else {
        return [f64::NAN; 3]; // unreachable: record lengths are validated at load
    };
    let mut basis = [0.0f64; N];
    basis[0] = 1.0;
    basis[1] = x;
    for k in 2..N {
        basis[k] = 2.0 * x * basis[k - 1] - basis[k - 2];
    }
    let (mut px, mut py, mut pz) = (0.0, 0.0, 0.0);
    for k in 0..N {
        px += cx[k] * basis[k];
        py += cy[k] * basis[k];
        pz += cz[k] * basis[k];
    }
    [px, py, pz]
}

/// Σ c_k T_k(x) by Clenshaw's recurrence.
#[inline(always)]
fn clenshaw(c: &[f64], x: f64) -> f64 {
    let two_x = 2.0 * x;
    let (mut b1, mut b2) = (0.0, 0.0);
    for &ck in c[1..].iter().rev() {
        let b0 = ck + two_x * b1 - b2;
        b2 = b1;
        b1 = b0;
    }
    c[0] + x * b1 - b2
}
