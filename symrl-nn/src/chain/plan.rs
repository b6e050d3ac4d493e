//! How a chain cuts its batch: segments of stages, each going through the batch in chunks
//! of whole images, and groups of chunks that sum their parameter gradients apart. A plan
//! depends on the sizes alone, never on the threads.

use std::ops::Range;

/// The bytes of values a chunk works on in the forward pass of its largest stage, at most
/// (unless it has one image): small enough to stay in the L1 and L2 caches with the
/// backward pass's values (about twice as many). Measured on the default network: 128 KiB
/// (3 images) is up to 10% faster than 512 KiB, and than 64 KiB.
const CHUNK_BYTES: usize = 128 << 10;

/// The chunks a batch is cut into at least (when it has as many images), so that a small
/// batch keeps the threads busy.
const MIN_CHUNKS: usize = 4;

/// The most bytes the partial parameter gradients of the groups of a backward pass may take
/// together, beyond the first two groups.
const PARTIAL_BYTES: usize = 4 << 20;

/// The most groups of chunks whose parameter gradients are summed apart (more than threads
/// on the machines this runs on, so that a stalled thread does not hold the others back).
const MAX_GROUPS: usize = 16;

/// Parameter bytes from which a stage goes through the whole batch at once: for each chunk
/// the kernel is read and its gradient read and written, which for large kernels costs more
/// than the chunk's values (and their products are wide enough to share the threads).
pub(super) const LARGE_PARAMS: usize = 256 << 10;

/// How a segment of a chain cuts its batch: chunks of whole images, and groups of
/// consecutive chunks (as many in each as can be, give or take one).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Plan {
    /// Images of the batch.
    batch: usize,
    /// Images per chunk (the last may have fewer), at least 1.
    images: usize,
    /// Groups of chunks (at most the chunks; 0 for no chunks).
    groups: usize,
}

impl Plan {
    /// The plan for `batch` images in cache-sized chunks of a multiple of `granule` images
    /// (which divides `batch`), for stages whose largest works on `values` values of `E` per
    /// image, with `params` parameter values.
    pub(super) fn chunked<E>(batch: usize, values: usize, params: usize, granule: usize) -> Self {
        let size = std::mem::size_of::<E>();
        let images = (CHUNK_BYTES / (values * size).max(1))
            .min(batch.div_ceil(MIN_CHUNKS))
            .max(1)
            .next_multiple_of(granule);
        let chunks = batch.div_ceil(images);
        let fit = (PARTIAL_BYTES / (params * size).max(1)).max(2);
        Plan {
            batch,
            images,
            groups: chunks.min(fit).min(MAX_GROUPS),
        }
    }

    /// The plan for `batch` images in one chunk.
    pub(super) fn whole(batch: usize) -> Self {
        Plan {
            batch,
            images: batch.max(1),
            groups: batch.min(1),
        }
    }

    /// The plan of chunks of `images` images in `groups` groups (tests choose their chunks
    /// with it).
    #[cfg(test)]
    pub(super) fn of_chunks(batch: usize, images: usize, groups: usize) -> Self {
        let plan = Plan {
            batch,
            images,
            groups,
        };
        assert!(images > 0 && groups <= plan.chunks() && (groups > 0) == (batch > 0));
        plan
    }

    /// The number of chunks.
    pub(super) fn chunks(&self) -> usize {
        self.batch.div_ceil(self.images)
    }

    /// The number of groups.
    pub(super) fn groups(&self) -> usize {
        self.groups
    }

    /// The chunks of group `group`.
    pub(super) fn chunks_of(&self, group: usize) -> Range<usize> {
        let share = |g: usize| g * self.chunks() / self.groups.max(1);
        share(group)..share(group + 1)
    }

    /// The images of chunk `chunk`.
    pub(super) fn images_of(&self, chunk: usize) -> Range<usize> {
        chunk * self.images..((chunk + 1) * self.images).min(self.batch)
    }

    /// The threads of each product when `parallel` chunks (groups) run in parallel: all of
    /// them for a single one, otherwise one.
    pub(super) fn product_threads(parallel: usize) -> usize {
        if parallel > 1 {
            1
        } else {
            rayon::current_num_threads()
        }
    }

    /// `data`, `per_image` values per image, cut into the chunks of the plan.
    pub(super) fn cut<'a, E>(&self, mut data: &'a mut [E], per_image: usize) -> Vec<&'a mut [E]> {
        (0..self.chunks())
            .map(|chunk| {
                let len = self.images_of(chunk).len() * per_image;
                let (head, tail) = std::mem::take(&mut data).split_at_mut(len);
                data = tail;
                head
            })
            .collect()
    }

    /// For each chunk, its part of each of `slots` (`None` for a slot without a buffer),
    /// each given with its values per image.
    pub(super) fn parts<'a, E>(
        &self,
        slots: Vec<(Option<&'a mut [E]>, usize)>,
    ) -> Vec<Vec<Option<&'a mut [E]>>> {
        let mut parts: Vec<Vec<Option<&mut [E]>>> =
            (0..self.chunks()).map(|_| Vec::new()).collect();
        for (slot, per_image) in slots {
            match slot {
                Some(data) => parts
                    .iter_mut()
                    .zip(self.cut(data, per_image))
                    .for_each(|(p, part)| p.push(Some(part))),
                None => parts.iter_mut().for_each(|p| p.push(None)),
            }
        }
        parts
    }

    /// The part of `data` (`per_image` values per image) of chunk `chunk`.
    pub(super) fn part<'a, E>(&self, data: &'a [E], per_image: usize, chunk: usize) -> &'a [E] {
        let images = self.images_of(chunk);
        &data[images.start * per_image..images.end * per_image]
    }
}

/// A run of consecutive stages of a chain that go through the batch in the same chunks.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct Segment {
    /// The stages, by index.
    pub stages: Range<usize>,
    /// How they cut the batch.
    pub plan: Plan,
}

/// What the segmentation needs to know of a stage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct StageSize {
    /// Values the forward pass works on per image.
    pub values: usize,
    /// Parameter values (0 for a pooling).
    pub params: usize,
}

/// The segments of a chain of stages of the given sizes over `batch` images of `E`: runs
/// of stages with small parameters go through the batch in cache-sized chunks, runs with
/// large ones ([`LARGE_PARAMS`]) in one chunk; a stage without parameters joins the run
/// before it. The chunks of the first segment are multiples of `granule` images (the
/// members of an observation, for a first stage shared by them).
pub(super) fn segments<E>(batch: usize, sizes: &[StageSize], granule: usize) -> Vec<Segment> {
    let size = std::mem::size_of::<E>();
    let large = |s: &StageSize| s.params * size >= LARGE_PARAMS;
    let mut segments: Vec<(Range<usize>, bool)> = Vec::new();
    for (i, s) in sizes.iter().enumerate() {
        match segments.last_mut() {
            Some((stages, whole)) if s.params == 0 || large(s) == *whole => stages.end = i + 1,
            _ => segments.push((i..i + 1, large(s))),
        }
    }
    segments
        .into_iter()
        .map(|(stages, whole)| {
            let plan = if whole {
                Plan::whole(batch)
            } else {
                let part = &sizes[stages.clone()];
                let values = part.iter().map(|s| s.values).max().unwrap_or(0);
                let granule = if stages.start == 0 { granule } else { 1 };
                Plan::chunked::<E>(batch, values, part.iter().map(|s| s.params).sum(), granule)
            };
            Segment { stages, plan }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_depend_on_the_sizes_alone() {
        // Chunks of the cache budget, at least four of them, grouped by at most 16.
        let plan = Plan::chunked::<f32>(1000, 250, 100, 1);
        assert_eq!((plan.images, plan.chunks(), plan.groups()), (131, 8, 8));
        let plan = Plan::chunked::<f32>(10_000, 250, 100, 1);
        assert_eq!((plan.images, plan.chunks(), plan.groups()), (131, 77, 16));
        // Groups of 4 or 5 chunks, in order.
        let sizes: Vec<usize> = (0..16).map(|g| plan.chunks_of(g).len()).collect();
        assert_eq!(sizes.iter().sum::<usize>(), 77);
        assert!(sizes.iter().all(|&n| n == 4 || n == 5));
        assert_eq!((plan.chunks_of(0).start, plan.chunks_of(15).end), (0, 77));
        // Small batches: four chunks; one image: one chunk of one group.
        assert_eq!(Plan::chunked::<f32>(10, 1, 1, 1).images, 3);
        assert_eq!(Plan::chunked::<f32>(1, 1, 1, 1).chunks(), 1);
        // Huge images: one per chunk; many parameters: two groups.
        let plan = Plan::chunked::<f64>(6, 1 << 30, 1 << 30, 1);
        assert_eq!((plan.images, plan.groups()), (1, 2));
        assert_eq!(Plan::chunked::<f32>(0, 10, 10, 1).chunks(), 0);
        assert_eq!((Plan::whole(7).chunks(), Plan::whole(0).chunks()), (1, 0));
        // Chunks of whole observations of 4 members.
        assert_eq!(Plan::chunked::<f32>(12, 1, 1, 4).images, 4);
        assert_eq!(Plan::chunked::<f32>(64, 1 << 20, 1, 4).images, 4);
    }

    #[test]
    fn a_cut_covers_the_data_in_chunks() {
        let plan = Plan::chunked::<f32>(10, 1, 1, 1);
        let mut data: Vec<u32> = (0..20).collect();
        let parts: Vec<Vec<u32>> = plan.cut(&mut data, 2).iter().map(|p| p.to_vec()).collect();
        assert_eq!(parts.len(), plan.chunks());
        assert_eq!(parts.concat(), (0..20).collect::<Vec<_>>());
        for (chunk, part) in parts.iter().enumerate() {
            assert_eq!(plan.part(&data, 2, chunk), &part[..]);
        }
        assert!(plan
            .cut(&mut Vec::<u32>::new(), 0)
            .iter()
            .all(|p| p.is_empty()));
    }

    #[test]
    fn large_parameters_run_through_the_whole_batch() {
        let (small, large) = (1000, LARGE_PARAMS / 4);
        let stage = |params| StageSize {
            values: 100,
            params,
        };
        let sizes = [
            stage(small),
            stage(0),
            stage(small),
            stage(large),
            stage(0),
            stage(small),
        ];
        let segments = segments::<f32>(64, &sizes, 1);
        let ranges: Vec<_> = segments.iter().map(|s| s.stages.clone()).collect();
        assert_eq!(ranges, [0..3, 3..5, 5..6]);
        assert_eq!(
            segments[0].plan,
            Plan::chunked::<f32>(64, 100, 2 * small, 1)
        );
        assert_eq!(segments[1].plan, Plan::whole(64));
    }
}
