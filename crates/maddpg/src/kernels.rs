//! Fused element-wise kernels as candle custom ops (CPU, f32, contiguous inputs).
//!
//! candle's generic binary/unary ops walk an N-d iterator and push element by element; on the
//! `[N, B, H]` activations of an update that costs more than the matmuls. These kernels fuse
//! "bias add + activation" and "ReLU backward" into one tight, auto-vectorised pass each.
//! All take `[G, R, H]` activations (G = agents, R = batch rows) and `[G, 1, H]` biases.

use candle_core::backend::BackendStorage;
use candle_core::{bail, CpuStorage, CustomOp1, InplaceOp2, InplaceOp3, Layout, Shape, Tensor};

type CResult<T> = candle_core::Result<T>;

fn f32s<'a>(s: &'a CpuStorage, l: &Layout, op: &'static str) -> CResult<&'a [f32]> {
    let CpuStorage::F32(v) = s else { bail!("{op}: expected f32 storage, got {:?}", s.dtype()) };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => bail!("{op}: expected a contiguous input, got strides {:?}", l.stride()),
    }
}

/// `(groups, rows, width)` of a `[G, R, H]` activation whose bias is `[G, 1, H]`.
fn grh(l: &Layout, bias_len: usize, op: &'static str) -> CResult<(usize, usize, usize)> {
    let dims = l.shape().dims();
    let (g, h) = match dims {
        [g, _, h] => (*g, *h),
        _ => bail!("{op}: expected a rank-3 activation, got {:?}", dims),
    };
    if bias_len != g * h {
        bail!("{op}: bias has {bias_len} floats, activation {dims:?} needs {}", g * h);
    }
    Ok((g, dims[1], h))
}

/// Activation applied after the bias.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Act {
    Relu,
    Tanh,
    Identity,
}

fn f32s_mut<'a>(s: &'a mut CpuStorage, l: &Layout, op: &'static str) -> CResult<&'a mut [f32]> {
    let CpuStorage::F32(v) = s else { bail!("{op}: expected f32 storage, got {:?}", s.dtype()) };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&mut v[a..b]),
        None => bail!("{op}: expected a contiguous output, got strides {:?}", l.stride()),
    }
}

/// `z <- act(z + b)` in place.
struct BiasAct(Act);

impl InplaceOp2 for BiasAct {
    fn name(&self) -> &'static str {
        "bias_act"
    }
    fn cpu_fwd(&self, s1: &mut CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> CResult<()> {
        let b = f32s(s2, l2, "bias_act")?;
        let (_, r, h) = grh(l1, b.len(), "bias_act")?;
        let z = f32s_mut(s1, l1, "bias_act")?;
        if h == 0 || r == 0 {
            return Ok(());
        }
        for (zg, bg) in z.chunks_exact_mut(r * h).zip(b.chunks_exact(h)) {
            for zr in zg.chunks_exact_mut(h) {
                match self.0 {
                    Act::Relu => zr.iter_mut().zip(bg).for_each(|(z, &b)| *z = (*z + b).max(0.0)),
                    Act::Tanh => zr.iter_mut().zip(bg).for_each(|(z, &b)| *z = (*z + b).tanh()),
                    Act::Identity => zr.iter_mut().zip(bg).for_each(|(z, &b)| *z += b),
                }
            }
        }
        Ok(())
    }
}

/// `a <- relu(a + c + b)` in place.
struct AddBiasRelu;

impl InplaceOp3 for AddBiasRelu {
    fn name(&self) -> &'static str {
        "add_bias_relu"
    }
    fn cpu_fwd(
        &self,
        s1: &mut CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> CResult<()> {
        let c = f32s(s2, l2, "add_bias_relu")?;
        let b = f32s(s3, l3, "add_bias_relu")?;
        let (_, r, h) = grh(l1, b.len(), "add_bias_relu")?;
        let a = f32s_mut(s1, l1, "add_bias_relu")?;
        if a.len() != c.len() {
            bail!("add_bias_relu: {} vs {} floats", a.len(), c.len());
        }
        if h == 0 || r == 0 {
            return Ok(());
        }
        for ((ag, cg), bg) in a.chunks_exact_mut(r * h).zip(c.chunks_exact(r * h)).zip(b.chunks_exact(h)) {
            for (ar, cr) in ag.chunks_exact_mut(h).zip(cg.chunks_exact(h)) {
                for ((a, &c), &b) in ar.iter_mut().zip(cr).zip(bg) {
                    *a = (*a + c + b).max(0.0);
                }
            }
        }
        Ok(())
    }
}

/// `g <- g * (h > 0)` in place.
struct ReluBwd;

impl InplaceOp2 for ReluBwd {
    fn name(&self) -> &'static str {
        "relu_bwd"
    }
    fn cpu_fwd(&self, s1: &mut CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> CResult<()> {
        let h = f32s(s2, l2, "relu_bwd")?;
        let g = f32s_mut(s1, l1, "relu_bwd")?;
        if g.len() != h.len() {
            bail!("relu_bwd: {} vs {} floats", g.len(), h.len());
        }
        g.iter_mut().zip(h).for_each(|(g, &h)| {
            if h <= 0.0 {
                *g = 0.0
            }
        });
        Ok(())
    }
}

struct SumRows;

impl CustomOp1 for SumRows {
    fn name(&self) -> &'static str {
        "sum_rows"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> CResult<(CpuStorage, Shape)> {
        let x = f32s(s, l, "sum_rows")?;
        let (g, r, h) = match l.shape().dims() {
            [g, r, h] => (*g, *r, *h),
            d => bail!("sum_rows: expected rank 3, got {d:?}"),
        };
        let mut out = vec![0f32; g * h];
        if h > 0 && r > 0 {
            for (xg, og) in x.chunks_exact(r * h).zip(out.chunks_exact_mut(h)) {
                for xr in xg.chunks_exact(h) {
                    for (o, &v) in og.iter_mut().zip(xr) {
                        *o += v;
                    }
                }
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((g, 1, h))))
    }
}

// The in-place ops below are only applied to tensors freshly produced by a matmul in this
// crate (sole owner of their storage), so mutating them cannot affect any other tensor.

/// `act(z + b)` with `z: [G, R, H]` (consumed, updated in place), `b: [G, 1, H]`.
pub(crate) fn bias_act(z: Tensor, b: &Tensor, act: Act) -> CResult<Tensor> {
    z.inplace_op2(b, &BiasAct(act))?;
    Ok(z)
}

/// `relu(a + c + b)` with `a` (consumed, updated in place), `c: [G, R, H]`, `b: [G, 1, H]`.
pub(crate) fn add_bias_relu(a: Tensor, c: &Tensor, b: &Tensor) -> CResult<Tensor> {
    a.inplace_op3(c, b, &AddBiasRelu)?;
    Ok(a)
}

/// `grad * (h > 0)` (grad consumed, updated in place): the ReLU backward, given its output `h`.
pub(crate) fn relu_bwd(grad: Tensor, h: &Tensor) -> CResult<Tensor> {
    grad.inplace_op2(h, &ReluBwd)?;
    Ok(grad)
}

/// Sum over the row axis: `[G, R, H] -> [G, 1, H]` (bias gradients).
pub(crate) fn sum_rows(x: &Tensor) -> CResult<Tensor> {
    x.apply_op1_no_bwd(&SumRows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Tensor};

    #[test]
    fn kernels_match_candle_ops() -> candle_core::Result<()> {
        let dev = Device::Cpu;
        let z = Tensor::arange(-12f32, 12f32, &dev)?.reshape((2, 3, 4))?;
        let c = Tensor::arange(0f32, 24f32, &dev)?.reshape((2, 3, 4))?.affine(0.1, -1.0)?;
        let b = Tensor::new(&[0.5f32, -0.5, 1.0, 0.0, 2.0, -2.0, 0.0, 1.0], &dev)?.reshape((2, 1, 4))?;
        let want = z.broadcast_add(&b)?.relu()?;
        assert_eq!(bias_act(z.copy()?, &b, Act::Relu)?.to_vec3::<f32>()?, want.to_vec3::<f32>()?);
        let want = z.broadcast_add(&b)?;
        assert_eq!(bias_act(z.copy()?, &b, Act::Identity)?.to_vec3::<f32>()?, want.to_vec3::<f32>()?);
        let want = (&z + &c)?.broadcast_add(&b)?.relu()?;
        assert_eq!(add_bias_relu(z.copy()?, &c, &b)?.to_vec3::<f32>()?, want.to_vec3::<f32>()?);
        let h = z.relu()?;
        let want = (&c * h.gt(0f32)?.to_dtype(candle_core::DType::F32)?)?;
        assert_eq!(relu_bwd(c.copy()?, &h)?.to_vec3::<f32>()?, want.to_vec3::<f32>()?);
        let want = z.sum_keepdim(1)?;
        assert_eq!(sum_rows(&z)?.to_vec3::<f32>()?, want.to_vec3::<f32>()?);
        let t = bias_act(z.copy()?, &b, Act::Tanh)?.to_vec3::<f32>()?;
        let want = z.broadcast_add(&b)?.tanh()?.to_vec3::<f32>()?;
        for (x, y) in t.iter().flatten().flatten().zip(want.iter().flatten().flatten()) {
            assert!((x - y).abs() < 1e-6);
        }
        Ok(())
    }

    #[test]
    fn non_contiguous_input_is_an_error_not_a_panic() -> candle_core::Result<()> {
        let dev = Device::Cpu;
        let z = Tensor::zeros((2, 4, 3), candle_core::DType::F32, &dev)?.transpose(1, 2)?;
        let b = Tensor::zeros((2, 1, 4), candle_core::DType::F32, &dev)?;
        assert!(bias_act(z, &b, Act::Relu).is_err());
        Ok(())
    }
}
