//! Helpers of the `nn_*` integration tests: random data, reference loops, finite differences.
#![allow(dead_code)] // each test crate uses its own part

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// `n` values uniform in `[-1, 1)`, reproducible from `seed`.
pub fn random_values(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect()
}

/// Central finite differences of `f` at `x`, one partial derivative per element.
pub fn numeric_grad(x: &[f64], f: impl Fn(&[f64]) -> f64) -> Vec<f64> {
    const EPS: f64 = 1e-6;
    let mut probe = x.to_vec();
    (0..x.len())
        .map(|i| {
            probe[i] = x[i] + EPS;
            let up = f(&probe);
            probe[i] = x[i] - EPS;
            let down = f(&probe);
            probe[i] = x[i];
            (up - down) / (2.0 * EPS)
        })
        .collect()
}

/// Asserts that two vectors agree to `tol`, relative to the larger magnitude (at least 1).
pub fn assert_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: lengths differ");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let scale = g.abs().max(w.abs()).max(1.0);
        assert!(
            (g - w).abs() <= tol * scale,
            "{what}[{i}]: got {g}, want {w} (tolerance {tol})"
        );
    }
}

/// A convolution case: input `[batch, rows, cols, cin]`, kernel `[kr, kc, cin, cout]`,
/// "same" or "valid" padding, a relu on the output or none.
#[derive(Clone, Copy, Debug)]
pub struct ConvCase {
    pub batch: usize,
    pub rows: usize,
    pub cols: usize,
    pub cin: usize,
    pub cout: usize,
    pub kernel: (usize, usize),
    pub stride: usize,
    pub same: bool,
    pub relu: bool,
}

impl ConvCase {
    /// Random `[input, kernel, bias, output weights]` of this case's sizes, from `seed`.
    pub fn random_operands(&self, seed: u64) -> [Vec<f64>; 4] {
        [
            random_values(self.input_len(), seed),
            random_values(self.kernel_len(), seed + 1),
            random_values(self.cout, seed + 2),
            random_values(self.output_len(), seed + 3),
        ]
    }

    /// Output size and padding before, along one axis, from Keras' documented rule.
    fn axis(&self, input: usize, kernel: usize) -> (usize, usize) {
        if self.same {
            let out = input.div_ceil(self.stride);
            let needed = (out - 1) * self.stride + kernel;
            let total = needed.saturating_sub(input);
            (out, total / 2)
        } else {
            ((input - kernel) / self.stride + 1, 0)
        }
    }

    /// `(out_rows, out_cols, pad_top, pad_left)`.
    pub fn out_geometry(&self) -> (usize, usize, usize, usize) {
        let (oh, pt) = self.axis(self.rows, self.kernel.0);
        let (ow, pl) = self.axis(self.cols, self.kernel.1);
        (oh, ow, pt, pl)
    }

    pub fn input_len(&self) -> usize {
        self.batch * self.rows * self.cols * self.cin
    }

    pub fn kernel_len(&self) -> usize {
        self.kernel.0 * self.kernel.1 * self.cin * self.cout
    }

    pub fn output_len(&self) -> usize {
        let (oh, ow, _, _) = self.out_geometry();
        self.batch * oh * ow * self.cout
    }

    /// Calls `f(input index, kernel index, output index)` for every product of the
    /// convolution, written as the textbook loop over output pixels and kernel taps.
    fn for_each_tap(&self, mut f: impl FnMut(usize, usize, usize)) {
        let (oh, ow, pt, pl) = self.out_geometry();
        let (kr, kc) = self.kernel;
        for b in 0..self.batch {
            for oy in 0..oh {
                for ox in 0..ow {
                    for ky in 0..kr {
                        for kx in 0..kc {
                            let iy = (oy * self.stride + ky) as isize - pt as isize;
                            let ix = (ox * self.stride + kx) as isize - pl as isize;
                            if iy < 0
                                || ix < 0
                                || iy >= self.rows as isize
                                || ix >= self.cols as isize
                            {
                                continue;
                            }
                            for ci in 0..self.cin {
                                for co in 0..self.cout {
                                    let i = ((b * self.rows + iy as usize) * self.cols
                                        + ix as usize)
                                        * self.cin
                                        + ci;
                                    let k = ((ky * kc + kx) * self.cin + ci) * self.cout + co;
                                    let o = ((b * oh + oy) * ow + ox) * self.cout + co;
                                    f(i, k, o);
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    /// The convolution by the textbook loop.
    pub fn naive_forward(&self, x: &[f64], k: &[f64], bias: &[f64]) -> Vec<f64> {
        let mut out: Vec<f64> = (0..self.output_len())
            .map(|o| bias[o % self.cout])
            .collect();
        self.for_each_tap(|i, kk, o| out[o] += x[i] * k[kk]);
        if self.relu {
            out.iter_mut().for_each(|v| *v = v.max(0.0));
        }
        out
    }

    /// Gradients `(input, kernel, bias)` of `sum(out * grad_out)` by the textbook loop.
    pub fn naive_backward(
        &self,
        x: &[f64],
        k: &[f64],
        b: &[f64],
        grad_out: &[f64],
    ) -> [Vec<f64>; 3] {
        let out = self.naive_forward(x, k, b);
        let grad_out: Vec<f64> = grad_out
            .iter()
            .zip(&out)
            .map(|(&g, &o)| if self.relu && o <= 0.0 { 0.0 } else { g })
            .collect();
        let mut gx = vec![0.0; x.len()];
        let mut gk = vec![0.0; k.len()];
        let mut gb = vec![0.0; self.cout];
        self.for_each_tap(|i, kk, o| {
            gx[i] += grad_out[o] * k[kk];
            gk[kk] += grad_out[o] * x[i];
        });
        for (o, g) in grad_out.iter().enumerate() {
            gb[o % self.cout] += g;
        }
        [gx, gk, gb]
    }
}
