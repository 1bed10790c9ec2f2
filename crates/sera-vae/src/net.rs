//! Dense layers on row-major `f32` matrices, with the forward and backward passes written
//! out by hand on top of the `gemm` crate's matrix product.
//!
//! Why not an autograd framework: this network is eight dense layers; the whole training
//! step is twenty-odd matrix products plus a few element-wise passes. Written directly, the
//! products run at the GEMM kernel's speed and nothing else is allocated per step (see the
//! crate docs for the measured comparison with candle).

use gemm::Parallelism;
use rand::Rng;

/// `c (m×n) = [c +] a (m×k) · b (k×n)`, every matrix row-major; `ta` / `tb` read `a` / `b`
/// transposed (stored as k×m / n×k).
///
/// # Panics
/// When a slice is shorter than its shape.
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    c: &mut [f32],
    a: &[f32],
    b: &[f32],
    m: usize,
    k: usize,
    n: usize,
    ta: bool,
    tb: bool,
    accumulate: bool,
) {
    matmul_on(c, a, b, m, k, n, ta, tb, accumulate, 1);
}

/// [`matmul`] splitting the product over up to `threads` rayon threads (1 = this thread).
///
/// # Panics
/// When a slice is shorter than its shape.
#[allow(clippy::too_many_arguments)]
pub fn matmul_on(
    c: &mut [f32],
    a: &[f32],
    b: &[f32],
    m: usize,
    k: usize,
    n: usize,
    ta: bool,
    tb: bool,
    accumulate: bool,
    threads: usize,
) {
    assert!(
        c.len() >= m * n && a.len() >= m * k && b.len() >= k * n,
        "matmul shapes"
    );
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            c[..m * n].fill(0.0);
        }
        return;
    }
    let (a_rs, a_cs) = if ta { (1, m as isize) } else { (k as isize, 1) };
    let (b_rs, b_cs) = if tb { (1, k as isize) } else { (n as isize, 1) };
    // Small products are faster on one thread than split.
    let par = if threads > 1 && m * n * k >= 1 << 16 {
        Parallelism::Rayon(threads)
    } else {
        Parallelism::None
    };
    // SAFETY: the asserts above keep every accessed element inside the slices; strides
    // describe row-major storage of exactly these shapes.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.as_ptr(),
            a_cs,
            a_rs,
            b.as_ptr(),
            b_cs,
            b_rs,
            if accumulate { 1.0 } else { 0.0 },
            1.0,
            false,
            false,
            false,
            par,
        );
    }
}

/// A dense layer `y = x W + b`, `W` stored `inputs × outputs`.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    /// Inputs.
    pub inputs: usize,
    /// Outputs.
    pub outputs: usize,
    /// Weights, row-major `inputs × outputs`.
    pub w: Vec<f32>,
    /// Bias, `outputs`.
    pub b: Vec<f32>,
}

impl Dense {
    /// PyTorch's default initialisation: weights and bias uniform in ±1/√inputs.
    pub fn new(inputs: usize, outputs: usize, rng: &mut impl Rng) -> Self {
        let bound = 1.0 / (inputs as f32).sqrt();
        Self {
            inputs,
            outputs,
            w: (0..inputs * outputs)
                .map(|_| rng.random_range(-bound..bound))
                .collect(),
            b: (0..outputs)
                .map(|_| rng.random_range(-bound..bound))
                .collect(),
        }
    }

    /// `y (rows × outputs) = x W + b`, then ReLU when `relu`.
    pub fn forward(&self, x: &[f32], rows: usize, y: &mut [f32], relu: bool) {
        let n = self.outputs;
        for r in 0..rows {
            y[r * n..(r + 1) * n].copy_from_slice(&self.b);
        }
        matmul(y, x, &self.w, rows, self.inputs, n, false, false, true);
        if relu {
            for v in &mut y[..rows * n] {
                *v = v.max(0.0);
            }
        }
    }

    /// Backward pass: from `dy` (rows × outputs) and the input `x`, accumulates the weight
    /// and bias gradients into `gw`, `gb` and, when `dx` is given, writes `dx = dy Wᵀ`.
    pub fn backward(
        &self,
        x: &[f32],
        dy: &[f32],
        rows: usize,
        gw: &mut [f32],
        gb: &mut [f32],
        dx: Option<&mut [f32]>,
    ) {
        let n = self.outputs;
        matmul(gw, x, dy, self.inputs, rows, n, true, false, false);
        gb.fill(0.0);
        for r in 0..rows {
            for (g, d) in gb.iter_mut().zip(&dy[r * n..(r + 1) * n]) {
                *g += d;
            }
        }
        if let Some(dx) = dx {
            matmul(dx, dy, &self.w, rows, n, self.inputs, false, true, false);
        }
    }
}

/// `dz = da ⊙ [a > 0]`: the ReLU derivative, with `a` the layer's (post-ReLU) output.
pub fn relu_backward(da: &mut [f32], a: &[f32]) {
    for (d, &v) in da.iter_mut().zip(a) {
        if v <= 0.0 {
            *d = 0.0;
        }
    }
}
