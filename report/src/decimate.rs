//! A plot trace in bounded memory: min/max decimation.
//!
//! A run's plots are 1200 pixels wide, however long the run. A [`Decimated`]
//! trace keeps every sample until it holds [`Decimated::new`]'s `capacity`
//! points, then keeps, for each group of consecutive samples, the lowest and the
//! highest (in time order). When the groups fill the capacity again, pairs of
//! groups merge and the groups grow twice as long. A line through those points
//! covers, in every pixel column a group falls into, exactly the span the whole
//! trace covers there, so the plot looks the same with a bounded number of
//! points. The first and the last sample are kept too, so the time axis spans
//! the whole trace. Non-finite samples are left out of a group unless it has nothing else
//! (the plots skip them anyway).

/// One time series, at most `capacity + 2` points of it (`capacity` rounded up
/// to a multiple of 4, at least 8).
#[derive(Debug, Clone)]
pub struct Decimated {
    capacity: usize,
    /// Samples per group; 1 until the first decimation, then 4, 8, 16...
    stride: usize,
    /// Samples in the last group, when it is still filling.
    filling: usize,
    /// Every sample while `stride` is 1, else two points per group: the group's
    /// lowest and highest samples in time order (the same one twice when it has
    /// one).
    points: Vec<(f64, f64)>,
    first: Option<(f64, f64)>,
    last: Option<(f64, f64)>,
}

impl Decimated {
    /// Room for `capacity` points is allocated here and written once, so
    /// [`Decimated::push`] neither allocates nor touches new memory: the trace's
    /// memory is all taken when it starts.
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(8).next_multiple_of(4);
        let mut points = vec![(f64::NAN, f64::NAN); capacity];
        points.clear();
        Self {
            capacity,
            stride: 1,
            filling: 0,
            points,
            first: None,
            last: None,
        }
    }

    /// The next sample, later than the last.
    pub fn push(&mut self, time_s: f64, value: f64) {
        let point = (time_s, value);
        self.first.get_or_insert(point);
        self.last = Some(point);
        if self.stride == 1 {
            if self.points.len() == self.capacity {
                self.decimate();
                self.start_group(point);
            } else {
                self.points.push(point);
            }
            return;
        }
        if self.filling == 0 {
            if self.points.len() == self.capacity {
                self.decimate();
            }
            self.start_group(point);
        } else {
            let last = self.points.len() - 2;
            let [first, second] = [self.points[last], self.points[last + 1]];
            let [low, high] = extremes(&[first, second, point]);
            self.points[last] = low;
            self.points[last + 1] = high;
            self.filling += 1;
        }
        if self.filling == self.stride {
            self.filling = 0;
        }
    }

    fn start_group(&mut self, point: (f64, f64)) {
        self.points.push(point);
        self.points.push(point);
        self.filling = 1;
    }

    /// Halves the points: groups of four samples at the first call, then pairs
    /// of groups merged. Called when every group is complete.
    fn decimate(&mut self) {
        let points = &mut self.points;
        let merged = points.len() / 2;
        // At stride 1, four samples; after it, two groups of two points each.
        for group in 0..merged / 2 {
            let chunk = [
                points[4 * group],
                points[4 * group + 1],
                points[4 * group + 2],
                points[4 * group + 3],
            ];
            let [low, high] = extremes(&chunk);
            points[2 * group] = low;
            points[2 * group + 1] = high;
        }
        points.truncate(merged);
        self.stride = if self.stride == 1 { 4 } else { self.stride * 2 };
        self.filling = 0;
    }

    /// The points to draw, in time order (a group's single sample once).
    pub fn points(&self) -> Vec<(f64, f64)> {
        if self.stride == 1 {
            return self.points.clone();
        }
        let mut points = Vec::with_capacity(self.points.len() + 2);
        points.extend(
            self.first
                .filter(|first| Some(first) != self.points.first()),
        );
        for pair in self.points.chunks(2) {
            points.push(pair[0]);
            if let Some(&second) = pair.get(1)
                && second != pair[0]
            {
                points.push(second);
            }
        }
        points.extend(self.last.filter(|last| Some(last) != points.last()));
        points
    }

    /// Samples per point group: 1 while every sample is kept.
    pub fn stride(&self) -> usize {
        self.stride
    }
}

/// The lowest and the highest finite of `points` (in time order), in time
/// order; the first point twice when none is finite.
fn extremes(points: &[(f64, f64)]) -> [(f64, f64); 2] {
    let mut low: Option<usize> = None;
    let mut high: Option<usize> = None;
    for (index, point) in points.iter().enumerate() {
        if !point.1.is_finite() {
            continue;
        }
        if low.is_none_or(|low| point.1 < points[low].1) {
            low = Some(index);
        }
        if high.is_none_or(|high| point.1 > points[high].1) {
            high = Some(index);
        }
    }
    match (low, high) {
        (Some(low), Some(high)) => [points[low.min(high)], points[low.max(high)]],
        _ => [points[0]; 2],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_sample_is_kept_up_to_the_capacity() {
        let mut trace = Decimated::new(16);
        for k in 0..16 {
            trace.push(k as f64, (k * k) as f64);
        }
        assert_eq!(trace.stride(), 1);
        let expected: Vec<(f64, f64)> = (0..16).map(|k| (k as f64, (k * k) as f64)).collect();
        assert_eq!(trace.points(), expected);
    }

    #[test]
    fn a_long_trace_keeps_its_extremes_in_bounded_points() {
        let mut trace = Decimated::new(64);
        let n = 100_000;
        let value = |k: usize| ((k as f64) * 0.01).sin() + if k == 54_321 { 5.0 } else { 0.0 };
        for k in 0..n {
            trace.push(k as f64, value(k));
        }
        let points = trace.points();
        assert!(points.len() <= 66, "{} points", points.len());
        // The whole time span.
        assert_eq!(points.first(), Some(&(0.0, value(0))));
        assert_eq!(points.last(), Some(&((n - 1) as f64, value(n - 1))));
        assert!(trace.stride() > 1);
        // In time order, the spike kept, the range the whole trace's.
        assert!(points.windows(2).all(|pair| pair[0].0 < pair[1].0));
        assert!(points.contains(&(54_321.0, value(54_321))));
        let lowest = points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let all_lowest = (0..n).map(value).fold(f64::INFINITY, f64::min);
        assert_eq!(lowest, all_lowest);
        // Every kept point is a sample.
        assert!(points.iter().all(|&(t, v)| v == value(t as usize)));
    }

    #[test]
    fn each_group_spans_what_its_samples_span() {
        let mut trace = Decimated::new(8);
        let values = [3.0, -1.0, 2.0, 7.0, 0.0, 0.5, f64::NAN, -4.0, 1.0];
        for (k, value) in values.iter().enumerate() {
            trace.push(k as f64, *value);
        }
        // The first sample, then stride 4: [3, -1, 2, 7] -> (1, -1), (3, 7);
        // [0, 0.5, NaN, -4] -> (5, 0.5), (7, -4); then the 1.0 alone.
        assert_eq!(trace.stride(), 4);
        assert_eq!(
            trace.points(),
            vec![
                (0.0, 3.0),
                (1.0, -1.0),
                (3.0, 7.0),
                (5.0, 0.5),
                (7.0, -4.0),
                (8.0, 1.0)
            ]
        );
    }
}
