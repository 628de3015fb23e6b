//! tract-onnx: parse, fix the input to 1 x 3 x H x W, optimise, run.

use std::path::Path;
use std::sync::Arc;

use tract_onnx::prelude::*;

use crate::backend::{input_size, Backend, Loaded};
use crate::decode::anchor_count;
use crate::error::{DetectError, Result};

/// The input size taken when the model leaves it open (ultralytics' default).
const DEFAULT_SIZE: usize = 640;

struct TractBackend {
    plan: Arc<TypedRunnableModel>,
    shape: [usize; 4],
}

pub(crate) fn load(path: &Path, size: Option<u32>) -> Result<Loaded> {
    let model_err = |e: TractError| DetectError::Model {
        path: path.to_owned(),
        msg: format!("{e:#}"),
    };
    let mut model = tract_onnx::onnx().model_for_path(path).map_err(model_err)?;
    let names = model
        .properties
        .get("onnx.metadata_props.names")
        .and_then(|t| {
            t.try_as_plain_ram()
                .ok()?
                .to_scalar::<String>()
                .ok()
                .cloned()
        });
    if model.inputs.len() != 1 || model.outputs.is_empty() {
        return Err(DetectError::Model {
            path: path.to_owned(),
            msg: format!(
                "a YOLOv8 model has one input and one output, this one {} and {}",
                model.inputs.len(),
                model.outputs.len()
            ),
        });
    }
    let declared = model
        .input_fact(0)
        .map_err(model_err)?
        .shape
        .as_concrete_finite()
        .ok()
        .flatten();
    let shape: Vec<usize> = match (size, declared) {
        (Some(s), _) => vec![1, 3, s as usize, s as usize],
        (None, Some(d)) => d.to_vec(),
        (None, None) => vec![1, 3, DEFAULT_SIZE, DEFAULT_SIZE],
    };
    let (w, h) = input_size(&shape)?;
    model
        .set_input_fact(0, f32::fact(&shape).into())
        .map_err(model_err)?;
    let typed = model.into_optimized().map_err(model_err)?;
    let output_shape = typed
        .output_fact(0)
        .ok()
        .and_then(|f| f.shape.as_concrete().map(|s| s.to_vec()));
    if let Some(s) = &output_shape {
        let n = anchor_count(w, h);
        if !(s.len() == 3 && s[0] == 1 && s[1] > 4 && s[2] == n) {
            return Err(DetectError::OutputShape {
                expected: format!("1 x (4 + classes) x {n} for a {w} x {h} input"),
                got: s
                    .iter()
                    .map(|d| d.to_string())
                    .collect::<Vec<_>>()
                    .join(" x "),
            });
        }
    }
    let plan = typed.into_runnable().map_err(model_err)?;
    Ok(Loaded {
        backend: Box::new(TractBackend {
            plan,
            shape: [1, 3, h as usize, w as usize],
        }),
        input_w: w,
        input_h: h,
        output_shape,
        names,
    })
}

impl Backend for TractBackend {
    fn run(&mut self, input: &[f32], out: &mut Vec<f32>) -> Result<Vec<usize>> {
        let err = |e: TractError| DetectError::Inference(format!("{e:#}"));
        let t = Tensor::from_shape(&self.shape, input).map_err(err)?;
        let outputs = self.plan.run(tvec!(t.into_tvalue())).map_err(err)?;
        let o = outputs
            .first()
            .ok_or_else(|| DetectError::Inference("the model returned no output".into()))?;
        let view = o.try_as_plain_ram().map_err(err)?;
        let data = view.as_slice::<f32>().map_err(err)?;
        out.clear();
        out.extend_from_slice(data);
        Ok(o.shape().to_vec())
    }
}
