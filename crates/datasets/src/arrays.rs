//! The one table of the arrays of `data.npz`: each array's key, element type, shape (as the
//! settings imply it), description and the [`Dataset`] field it lives in. Saving, loading,
//! streaming and the manifest's `arrays` all go through [`ARRAYS`], so an array is named in
//! one place and a reordered or misspelt entry cannot swap two arrays.

use std::collections::BTreeMap;

use ndarray::{ArrayD, ArrayViewD, ShapeError};

use crate::dataset::{ArraySpec, Dataset};
use crate::spec::DatasetSpec;

/// Element type of an array of `data.npz`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Dtype {
    U8,
    I64,
    F64,
}

impl Dtype {
    /// numpy's name, as the manifest lists it.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Dtype::U8 => "uint8",
            Dtype::I64 => "int64",
            Dtype::F64 => "float64",
        }
    }
}

/// One axis of an array, as a size the settings fix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Dim {
    /// N, the samples.
    Samples,
    /// N + 1 (the motion offsets).
    SamplesPlusOne,
    /// M, the segment slots.
    Slots,
    /// D, the degrees of freedom.
    Dofs,
    /// The image's channels, height and width.
    Channels,
    Height,
    Width,
    /// Basis functions of the segment, CIMEDNet(=) and CIMEDNet(+) DMPs.
    SegmentBfs,
    EqBfs,
    PlusBfs,
    /// Rows of all dense motions stacked.
    MotionRows,
}

/// The sizes that fix every array's shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Sizes {
    pub n: usize,
    pub m: usize,
    pub d: usize,
    /// `[C, H, W]`.
    pub image: [usize; 3],
    /// Basis functions of the segment, CIMEDNet(=) and CIMEDNet(+) DMPs.
    pub bfs: [usize; 3],
    pub motion_rows: usize,
}

impl Sizes {
    /// The sizes of a dataset of `spec` with images of `image` shape and `motion_rows` rows
    /// of dense motion.
    pub(crate) fn new(spec: &DatasetSpec, image: [usize; 3], motion_rows: usize) -> Self {
        let dmps = &spec.dmps;
        Sizes {
            n: spec.count,
            m: spec.world.max_segments(),
            d: spec.world.n_dofs(),
            image,
            bfs: [
                dmps.segment.n_bfs,
                dmps.cimednet_eq.n_bfs,
                dmps.cimednet_plus.n_bfs,
            ],
            motion_rows,
        }
    }

    fn of(&self, dim: Dim) -> usize {
        match dim {
            Dim::Samples => self.n,
            Dim::SamplesPlusOne => self.n + 1,
            Dim::Slots => self.m,
            Dim::Dofs => self.d,
            Dim::Channels => self.image[0],
            Dim::Height => self.image[1],
            Dim::Width => self.image[2],
            Dim::SegmentBfs => self.bfs[0],
            Dim::EqBfs => self.bfs[1],
            Dim::PlusBfs => self.bfs[2],
            Dim::MotionRows => self.motion_rows,
        }
    }
}

/// A view of one array of a dataset, of its element type.
pub(crate) enum NpzArray<'a> {
    U8(ArrayViewD<'a, u8>),
    I64(ArrayViewD<'a, i64>),
    F64(ArrayViewD<'a, f64>),
}

impl NpzArray<'_> {
    /// The view's shape.
    pub(crate) fn shape(&self) -> &[usize] {
        match self {
            NpzArray::U8(a) => a.shape(),
            NpzArray::I64(a) => a.shape(),
            NpzArray::F64(a) => a.shape(),
        }
    }
}

/// Where an array lives in a [`Dataset`]: how to view it and how to put a read array there
/// (which fails if the array has the wrong number of dimensions). The variant is the
/// element type.
#[derive(Clone, Copy)]
pub(crate) enum Field {
    U8(
        fn(&Dataset) -> ArrayViewD<'_, u8>,
        fn(&mut Dataset, ArrayD<u8>) -> Result<(), ShapeError>,
    ),
    I64(
        fn(&Dataset) -> ArrayViewD<'_, i64>,
        fn(&mut Dataset, ArrayD<i64>) -> Result<(), ShapeError>,
    ),
    F64(
        fn(&Dataset) -> ArrayViewD<'_, f64>,
        fn(&mut Dataset, ArrayD<f64>) -> Result<(), ShapeError>,
    ),
}

/// One array of `data.npz`.
#[derive(Clone, Copy)]
pub(crate) struct ArrayEntry {
    /// The key in `data.npz` and in the manifest's `arrays`.
    pub key: &'static str,
    /// Its shape, axis by axis.
    pub dims: &'static [Dim],
    /// What it holds, as the manifest says.
    pub description: &'static str,
    /// Its element type and field.
    pub field: Field,
}

impl ArrayEntry {
    /// The element type.
    pub(crate) fn dtype(&self) -> Dtype {
        match self.field {
            Field::U8(..) => Dtype::U8,
            Field::I64(..) => Dtype::I64,
            Field::F64(..) => Dtype::F64,
        }
    }

    /// The shape the settings `sizes` imply.
    pub(crate) fn shape(&self, sizes: &Sizes) -> Vec<usize> {
        self.dims.iter().map(|&dim| sizes.of(dim)).collect()
    }

    /// This array of `dataset`.
    pub(crate) fn view<'a>(&self, dataset: &'a Dataset) -> NpzArray<'a> {
        match self.field {
            Field::U8(view, _) => NpzArray::U8(view(dataset)),
            Field::I64(view, _) => NpzArray::I64(view(dataset)),
            Field::F64(view, _) => NpzArray::F64(view(dataset)),
        }
    }

    /// The manifest's entry for this array with `shape`.
    pub(crate) fn spec(&self, shape: Vec<usize>) -> ArraySpec {
        ArraySpec {
            dtype: self.dtype().name().into(),
            shape,
            description: self.description.into(),
        }
    }
}

/// A field's view and store functions, as closures over the field's path.
macro_rules! field {
    ($variant:ident, $($path:ident).+) => {
        Field::$variant(
            |d| d.$($path).+.view().into_dyn(),
            |d, a| a.into_dimensionality().map(|a| d.$($path).+ = a),
        )
    };
}

use Dim::*;

/// The arrays of `data.npz`, in the order they are written.
pub(crate) const ARRAYS: [ArrayEntry; 17] = [
    ArrayEntry {
        key: "images",
        dims: &[Samples, Channels, Height, Width],
        description: "input images, uint8, channels first",
        field: field!(U8, images),
    },
    ArrayEntry {
        key: "seg_count",
        dims: &[Samples],
        description: "n, the real segments of each sample",
        field: field!(I64, segments.count),
    },
    ArrayEntry {
        key: "seg_mask",
        dims: &[Samples, Slots],
        description: "1 where the segment slot is real, 0 where padded",
        field: field!(U8, segments.mask),
    },
    ArrayEntry {
        key: "seg_y0",
        dims: &[Samples, Slots, Dofs],
        description: "segment DMP start (N, M, D)",
        field: field!(F64, segments.y0),
    },
    ArrayEntry {
        key: "seg_goal",
        dims: &[Samples, Slots, Dofs],
        description: "segment DMP goal (N, M, D), pydmps offset included",
        field: field!(F64, segments.goal),
    },
    ArrayEntry {
        key: "seg_w",
        dims: &[Samples, Slots, Dofs, SegmentBfs],
        description: "segment DMP weights (N, M, D, bf)",
        field: field!(F64, segments.w),
    },
    ArrayEntry {
        key: "seg_tau",
        dims: &[Samples, Slots],
        description: "segment DMP tau (N, M)",
        field: field!(F64, segments.tau),
    },
    ArrayEntry {
        key: "eq_y0",
        dims: &[Samples, Dofs],
        description: "CIMEDNet(=) DMP start (N, D)",
        field: field!(F64, cimednet_eq.y0),
    },
    ArrayEntry {
        key: "eq_goal",
        dims: &[Samples, Dofs],
        description: "CIMEDNet(=) DMP goal (N, D)",
        field: field!(F64, cimednet_eq.goal),
    },
    ArrayEntry {
        key: "eq_w",
        dims: &[Samples, Dofs, EqBfs],
        description: "CIMEDNet(=) DMP weights (N, D, M*bf)",
        field: field!(F64, cimednet_eq.w),
    },
    ArrayEntry {
        key: "eq_tau",
        dims: &[Samples],
        description: "CIMEDNet(=) DMP tau (N,)",
        field: field!(F64, cimednet_eq.tau),
    },
    ArrayEntry {
        key: "plus_y0",
        dims: &[Samples, Dofs],
        description: "CIMEDNet(+) DMP start (N, D)",
        field: field!(F64, cimednet_plus.y0),
    },
    ArrayEntry {
        key: "plus_goal",
        dims: &[Samples, Dofs],
        description: "CIMEDNet(+) DMP goal (N, D)",
        field: field!(F64, cimednet_plus.goal),
    },
    ArrayEntry {
        key: "plus_w",
        dims: &[Samples, Dofs, PlusBfs],
        description: "CIMEDNet(+) DMP weights (N, D, bf)",
        field: field!(F64, cimednet_plus.w),
    },
    ArrayEntry {
        key: "plus_tau",
        dims: &[Samples],
        description: "CIMEDNet(+) DMP tau (N,)",
        field: field!(F64, cimednet_plus.tau),
    },
    ArrayEntry {
        key: "motion",
        dims: &[MotionRows, Dofs],
        description: "dense ground-truth motions stacked (steps, D)",
        field: field!(F64, motion),
    },
    ArrayEntry {
        key: "motion_offsets",
        dims: &[SamplesPlusOne],
        description: "sample i is motion rows offsets[i]..offsets[i+1]",
        field: field!(I64, motion_offsets),
    },
];

/// The manifest's `arrays`: every array of [`ARRAYS`] with the shape `shape_of` gives it.
pub(crate) fn array_specs(
    shape_of: impl Fn(&ArrayEntry) -> Vec<usize>,
) -> BTreeMap<String, ArraySpec> {
    ARRAYS
        .iter()
        .map(|e| (e.key.to_string(), e.spec(shape_of(e))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{generate, DatasetSpec};
    use tasks::TaskKind;

    fn small() -> Dataset {
        generate(&DatasetSpec::paper(TaskKind::Cutting, 4, 1), &|| {}).unwrap()
    }

    /// The values of an array view, as f64, with its shape.
    fn values(a: &NpzArray<'_>) -> (Vec<usize>, Vec<f64>) {
        let v = match a {
            NpzArray::U8(a) => a.iter().map(|&v| f64::from(v)).collect(),
            NpzArray::I64(a) => a.iter().map(|&v| v as f64).collect(),
            NpzArray::F64(a) => a.iter().copied().collect(),
        };
        (a.shape().to_vec(), v)
    }

    #[test]
    fn keys_are_unique_and_every_shape_rule_fits_the_assembled_arrays() {
        let data = small();
        let mut keys: Vec<&str> = ARRAYS.iter().map(|e| e.key).collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), ARRAYS.len());
        let sizes = Sizes::new(
            &data.manifest.spec,
            data.manifest.image_shape,
            data.motion.nrows(),
        );
        for e in &ARRAYS {
            assert_eq!(e.view(&data).shape(), e.shape(&sizes), "{}", e.key);
            let listed = &data.manifest.arrays[e.key];
            assert_eq!(listed.dtype, e.dtype().name(), "{}", e.key);
        }
        assert_eq!(data.manifest.arrays.len(), ARRAYS.len());
    }

    /// Each entry's store puts an array where its view reads it, and into no other entry's
    /// field.
    #[test]
    fn each_entry_stores_into_the_field_it_views() {
        let data = small();
        for (i, e) in ARRAYS.iter().enumerate() {
            let mut changed = data.clone();
            let shape = vec![i + 2; e.dims.len()];
            let size: usize = shape.iter().product();
            let stored = match e.field {
                Field::U8(_, store) => store(
                    &mut changed,
                    ArrayD::from_shape_vec(shape.clone(), vec![7; size]).unwrap(),
                ),
                Field::I64(_, store) => store(
                    &mut changed,
                    ArrayD::from_shape_vec(shape.clone(), vec![7; size]).unwrap(),
                ),
                Field::F64(_, store) => store(
                    &mut changed,
                    ArrayD::from_shape_vec(shape.clone(), vec![7.0; size]).unwrap(),
                ),
            };
            stored.unwrap();
            assert_eq!(
                values(&e.view(&changed)),
                (shape, vec![7.0; size]),
                "{}",
                e.key
            );
            for other in ARRAYS.iter().filter(|o| o.key != e.key) {
                assert_eq!(
                    values(&other.view(&changed)),
                    values(&other.view(&data)),
                    "storing {} changed {}",
                    e.key,
                    other.key
                );
            }
        }
    }

    /// What `save` writes under each key is what `load` reads back under it, and the
    /// archive holds the keys in table order.
    #[test]
    fn save_then_load_round_trips_every_array_by_key() {
        let data = small();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("data");
        data.save(&dir, &[], false).unwrap();
        let loaded = Dataset::load(&dir).unwrap();
        for e in &ARRAYS {
            assert_eq!(
                values(&e.view(&loaded)),
                values(&e.view(&data)),
                "{}",
                e.key
            );
        }
        assert_eq!(loaded, data);
        let file = std::fs::File::open(dir.join(crate::DATA_FILE)).unwrap();
        let mut archive = zip::ZipArchive::new(file).unwrap();
        let names: Vec<String> = (0..archive.len())
            .map(|i| archive.by_index(i).unwrap().name().to_string())
            .collect();
        let keys: Vec<String> = ARRAYS.iter().map(|e| format!("{}.npy", e.key)).collect();
        assert_eq!(names, keys);
    }
}
