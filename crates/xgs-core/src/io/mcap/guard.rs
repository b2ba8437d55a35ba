//! A streaming MCAP message reader that checks every record's length fields before the mcap
//! crate parses it.
//!
//! mcap 0.26 parses strings through binrw, which reserves a string's declared length (up to
//! 4 GiB) before reading it, so a 60-byte corrupt file could ask for gigabytes (found by the
//! `mcap_reader` fuzz target). Here each string, byte array and map of a record must fit in
//! the record before [`::mcap::parse_record`] sees it. Otherwise this is `mcap::io::MessageReader`:
//! the same [`LinearReader`] (chunks decompressed with the crate's own zstd/lz4) and
//! [`ChannelAccumulator`] checks.

use std::borrow::Cow;
use std::io::Read;

use ::mcap::read::ChannelAccumulator;
use ::mcap::records::{Record, op};
use ::mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use ::mcap::{Message, parse_record};

pub(crate) struct GuardedReader {
    source: Box<dyn Read + Send>,
    reader: LinearReader,
    channels: ChannelAccumulator<'static>,
    past_data_end: bool,
    done: bool,
}

/// Byte walker over one record body; `None` = a field runs past the end.
struct Walk<'a>(&'a [u8]);

impl<'a> Walk<'a> {
    fn take(&mut self, n: u64) -> Option<&'a [u8]> {
        let n = usize::try_from(n).ok().filter(|&n| n <= self.0.len())?;
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Some(head)
    }
    fn int(&mut self, bytes: u64) -> Option<u64> {
        let b = self.take(bytes)?;
        Some(b.iter().rev().fold(0u64, |acc, &x| (acc << 8) | x as u64))
    }
    /// A u32-prefixed string or byte array.
    fn str(&mut self) -> Option<()> {
        let n = self.int(4)?;
        self.take(n).map(|_| ())
    }
    fn blob64(&mut self) -> Option<()> {
        let n = self.int(8)?;
        self.take(n).map(|_| ())
    }
    /// A map<string, string> (u32 byte length, then entries).
    fn str_map(&mut self) -> Option<()> {
        let n = self.int(4)?;
        let mut inner = Walk(self.take(n)?);
        while !inner.0.is_empty() {
            inner.str()?;
            inner.str()?;
        }
        Some(())
    }
    fn skip(&mut self, n: u64) -> Option<()> {
        self.take(n).map(|_| ())
    }
}

/// Whether every length field of the record fits inside it (layouts from the MCAP spec).
fn lengths_fit(opcode: u8, body: &[u8]) -> bool {
    let mut w = Walk(body);
    let ok = match opcode {
        op::HEADER => w.str().and_then(|_| w.str()),
        op::SCHEMA => w
            .skip(2)
            .and_then(|_| w.str())
            .and_then(|_| w.str())
            .and_then(|_| w.str()),
        op::CHANNEL => w
            .skip(4)
            .and_then(|_| w.str())
            .and_then(|_| w.str())
            .and_then(|_| w.str_map()),
        op::CHUNK => w.skip(28).and_then(|_| w.str()).and_then(|_| w.blob64()),
        op::MESSAGE_INDEX => w.skip(2).and_then(|_| w.str()),
        op::CHUNK_INDEX => w
            .skip(32)
            .and_then(|_| w.str())
            .and_then(|_| w.skip(8))
            .and_then(|_| w.str()),
        op::ATTACHMENT => w
            .skip(16)
            .and_then(|_| w.str())
            .and_then(|_| w.str())
            .and_then(|_| w.blob64()),
        op::ATTACHMENT_INDEX => w.skip(40).and_then(|_| w.str()).and_then(|_| w.str()),
        op::STATISTICS => w.skip(42).and_then(|_| w.str()),
        op::METADATA => w.str().and_then(|_| w.str_map()),
        op::METADATA_INDEX => w.skip(16).and_then(|_| w.str()),
        _ => Some(()),
    };
    ok.is_some()
}

impl GuardedReader {
    pub fn new(source: Box<dyn Read + Send>, options: LinearReaderOptions) -> Self {
        GuardedReader {
            source,
            reader: LinearReader::new_with_options(options),
            channels: ChannelAccumulator::default(),
            past_data_end: false,
            done: false,
        }
    }

    fn next_inner(&mut self) -> Option<Result<Message<'static>, String>> {
        loop {
            let event = match self.reader.next_event()? {
                Ok(e) => e,
                Err(e) => return Some(Err(e.to_string())),
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    let buf = self.reader.insert(need);
                    let n = loop {
                        match self.source.read(buf) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                            Err(e) => return Some(Err(format!("read error: {e}"))),
                        }
                    };
                    self.reader.notify_read(n);
                }
                LinearReadEvent::Record { opcode, data } => {
                    if !lengths_fit(opcode, data) {
                        return Some(Err(format!(
                            "record 0x{opcode:02x} has a length field past its end"
                        )));
                    }
                    if opcode == op::DATA_END {
                        // What follows is the summary, which repeats schemas and channels.
                        self.past_data_end = true;
                        continue;
                    }
                    let record = match parse_record(opcode, data) {
                        Ok(r) => r,
                        Err(e) => return Some(Err(e.to_string())),
                    };
                    if self.past_data_end {
                        continue;
                    }
                    let added = match record {
                        Record::Schema { header, data } => self
                            .channels
                            .add_schema(header, Cow::Owned(data.into_owned())),
                        Record::Channel(ch) => self.channels.add_channel(ch),
                        Record::Message { header, data } => {
                            let Some(channel) = self.channels.get(header.channel_id) else {
                                return Some(Err(format!(
                                    "message on unknown channel {}",
                                    header.channel_id
                                )));
                            };
                            return Some(Ok(Message {
                                channel,
                                sequence: header.sequence,
                                log_time: header.log_time,
                                publish_time: header.publish_time,
                                data: Cow::Owned(data.into_owned()),
                            }));
                        }
                        _ => Ok(()),
                    };
                    if let Err(e) = added {
                        return Some(Err(e.to_string()));
                    }
                }
            }
        }
    }
}

impl Iterator for GuardedReader {
    type Item = Result<Message<'static>, String>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let item = self.next_inner();
        if !matches!(item, Some(Ok(_))) {
            self.done = true;
        }
        item
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_past_the_record_are_refused() {
        let mut schema = vec![1, 0];
        schema.extend_from_slice(&0x9f9f_9f9fu32.to_le_bytes());
        schema.extend_from_slice(b"abc");
        assert!(!lengths_fit(op::SCHEMA, &schema));
        let mut ok = vec![1, 0];
        for s in [&b"name"[..], b"ros2msg", b""] {
            ok.extend_from_slice(&(s.len() as u32).to_le_bytes());
            ok.extend_from_slice(s);
        }
        assert!(lengths_fit(op::SCHEMA, &ok));
        assert!(!lengths_fit(op::SCHEMA, &ok[..ok.len() - 1]));
        // A metadata map whose entry claims more than the map holds.
        let mut meta = 0u32.to_le_bytes().to_vec();
        meta.extend_from_slice(&8u32.to_le_bytes());
        meta.extend_from_slice(&100u32.to_le_bytes());
        meta.extend_from_slice(b"abcd");
        assert!(!lengths_fit(op::METADATA, &meta));
    }
}
