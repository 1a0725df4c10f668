//! Signals: named real channels sampled every `dt` seconds.

/// A signal: `len` samples of every channel, sample `k` at time `k * dt`, plus named vectors
/// (groups of channels, such as `p = [x, y, z]`) that `in_box` can test.
#[derive(Clone, Debug, PartialEq)]
pub struct Signal {
    dt: f64,
    names: Vec<String>,
    vectors: Vec<(String, Vec<String>)>,
    data: Vec<Vec<f64>>,
}

/// Why a signal could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SignalError {
    /// The sample time is not a positive finite number.
    #[error("the sample time must be positive and finite, not {0}")]
    SampleTime(f64),
    /// Channels of different lengths.
    #[error("channel `{name}` has {len} samples, the first channel has {first}")]
    Length {
        /// The channel.
        name: String,
        /// Its length.
        len: usize,
        /// The first channel's length.
        first: usize,
    },
    /// A channel name given twice.
    #[error("channel `{0}` is given twice")]
    Duplicate(String),
    /// A vector that lists an unknown channel.
    #[error("vector `{vector}` lists `{channel}`, which is not a channel")]
    VectorChannel {
        /// The vector.
        vector: String,
        /// The missing channel.
        channel: String,
    },
    /// A non-finite sample.
    #[error("channel `{name}` sample {index} is {value}, not a finite number")]
    NotFinite {
        /// The channel.
        name: String,
        /// The sample index.
        index: usize,
        /// The value.
        value: f64,
    },
}

impl Signal {
    /// A signal from `(name, samples)` channels, all of the same length.
    ///
    /// # Errors
    /// Mismatched lengths, duplicate names, non-finite samples or a bad sample time.
    pub fn new(dt: f64, channels: Vec<(String, Vec<f64>)>) -> Result<Self, SignalError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SignalError::SampleTime(dt));
        }
        let first = channels.first().map_or(0, |c| c.1.len());
        let mut names = Vec::new();
        let mut data = Vec::new();
        for (name, v) in channels {
            if v.len() != first {
                return Err(SignalError::Length {
                    name,
                    len: v.len(),
                    first,
                });
            }
            if names.contains(&name) {
                return Err(SignalError::Duplicate(name));
            }
            if let Some((index, value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(SignalError::NotFinite {
                    name,
                    index,
                    value: *value,
                });
            }
            names.push(name);
            data.push(v);
        }
        Ok(Signal {
            dt,
            names,
            vectors: Vec::new(),
            data,
        })
    }

    /// Declares a named vector of channels, for `in_box(name, ...)`.
    ///
    /// # Errors
    /// A listed channel that the signal does not have.
    pub fn with_vector(mut self, name: &str, channels: &[&str]) -> Result<Self, SignalError> {
        for c in channels {
            if !self.names.iter().any(|n| n == c) {
                return Err(SignalError::VectorChannel {
                    vector: name.into(),
                    channel: (*c).into(),
                });
            }
        }
        self.vectors.push((
            name.into(),
            channels.iter().map(|c| c.to_string()).collect(),
        ));
        Ok(self)
    }

    /// The sample time, seconds.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The number of samples.
    pub fn len(&self) -> usize {
        self.data.first().map_or(0, |c| c.len())
    }

    /// Whether the signal has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The channel names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The index of a channel.
    pub fn channel(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The channels of a named vector.
    pub fn vector(&self, name: &str) -> Option<&[String]> {
        self.vectors
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, c)| c.as_slice())
    }

    /// The samples of channel `i`.
    pub fn samples(&self, i: usize) -> &[f64] {
        &self.data[i]
    }
}
