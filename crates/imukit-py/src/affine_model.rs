//! The methods the binding's affine 3-axis model classes share (`AccelerometerModel`,
//! `MagnetometerModel`: their core models are [`imukit_core::models::rows::AffineRows`]),
//! written once as the macro that makes each class's one `#[pymethods]` block.

/// The `#[pymethods]` block of the class `$ty` over the core model `$core` (in its
/// field `inner`): `new(params)`, `PARAMETER_NAMES`, `M`, `b`, `forward($x)`,
/// `compensate($z)` and `jacobian($x)` (rows (n, 3), the GIL released while they are
/// mapped; docs `$forward`, `$compensate`, `$jacobian`), then the class's own methods.
macro_rules! affine_model_methods {
    (
        $ty:ident, $core:ty, $x:ident, $z:ident,
        $forward:literal, $compensate:literal, $jacobian:literal,
        { $($own:tt)* }
    ) => {
        #[pymethods]
        impl $ty {
            #[new]
            fn new(params: PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<Self> {
                let p: Vec<f64> = params.as_array().to_vec();
                Ok($ty {
                    inner: <$core>::from_params(&p).map_err(value_error)?,
                })
            }

            /// Names of the 9 parameters, in vector order.
            #[classattr]
            #[pyo3(name = "PARAMETER_NAMES")]
            fn parameter_names() -> Vec<&'static str> {
                <$core>::PARAMETER_NAMES.to_vec()
            }

            #[getter(M)]
            fn m<'py>(&self, py: Python<'py>) -> Arr2<'py> {
                mat3_py(py, self.inner.m())
            }

            #[getter]
            fn b<'py>(&self, py: Python<'py>) -> Arr1<'py> {
                vec_py(py, self.inner.b().as_slice())
            }

            #[doc = $forward]
            fn forward<'py>(
                &self,
                py: Python<'py>,
                $x: PyArrayLike2<'py, f64, AllowTypeChange>,
            ) -> PyResult<Arr2<'py>> {
                let x = $x.as_array();
                let out = py.detach(|| self.inner.forward_rows(x)).map_err(value_error)?;
                Ok(out.into_pyarray(py))
            }

            #[doc = $compensate]
            fn compensate<'py>(
                &self,
                py: Python<'py>,
                $z: PyArrayLike2<'py, f64, AllowTypeChange>,
            ) -> PyResult<Arr2<'py>> {
                let z = $z.as_array();
                let out = py.detach(|| self.inner.compensate_rows(z)).map_err(value_error)?;
                Ok(out.into_pyarray(py))
            }

            #[doc = $jacobian]
            fn jacobian<'py>(
                &self,
                py: Python<'py>,
                $x: PyArrayLike2<'py, f64, AllowTypeChange>,
            ) -> PyResult<Arr3<'py>> {
                let x = $x.as_array();
                let out = py.detach(|| self.inner.jacobian_rows(x)).map_err(value_error)?;
                Ok(out.into_pyarray(py))
            }

            $($own)*
        }
    };
}

pub(crate) use affine_model_methods;
