// Reads MCAP files with Foxglove's own reader, @mcap/core, and checks them.
//
// Usage: NODE_PATH=target/js/node_modules node read_recordings.js FILE.mcap...
//
// Each file is read twice, with every CRC checked: by McapIndexedReader
// (footer, summary, chunk and message indexes; messages, attachments and
// metadata through the indexes) and by McapStreamReader (every record in
// order, chunks decompressed by @mcap/support's handlers). Both must see the
// same messages, attachments and metadata, and agree with the Statistics
// record (message, channel, schema, chunk, attachment and metadata counts,
// per-channel counts, start and end times). Every message is decoded with
// its channel's schema: protobuf through the schema's FileDescriptorSet
// (protobufjs, via @mcap/support), JSON as JSON.
//
// Prints one JSON document: per file what was read, and `problems` (empty
// when everything held). Exits 1 when any file has a problem.

"use strict";

const fs = require("node:fs");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const { loadDecompressHandlers, protobufFromBinaryDescriptor } = require("@mcap/support");

/** An IReadable over a file held in memory. */
function readable(bytes) {
  return {
    size: async () => BigInt(bytes.length),
    read: async (offset, length) => {
      const start = Number(offset);
      const end = start + Number(length);
      if (end > bytes.length) {
        throw new Error(`read of ${length} bytes at ${offset} runs past the file`);
      }
      return bytes.subarray(start, end);
    },
  };
}

/** Decodes messages with their schemas; counts what decoded. */
class Decoder {
  constructor(problems) {
    this.problems = problems;
    this.byChannel = new Map();
    this.decoded = {};
  }

  decoderFor(schema, channel) {
    if (this.byChannel.has(channel.id)) {
      return this.byChannel.get(channel.id);
    }
    let decode = null;
    try {
      if (channel.messageEncoding === "protobuf") {
        if (!schema || schema.encoding !== "protobuf") {
          throw new Error("a protobuf channel without a protobuf schema");
        }
        const root = protobufFromBinaryDescriptor(schema.data);
        const type = root.lookupType(schema.name);
        decode = (data) => type.toObject(type.decode(data), { longs: String });
      } else if (channel.messageEncoding === "json") {
        if (schema && schema.encoding === "jsonschema") {
          JSON.parse(new TextDecoder().decode(schema.data));
        }
        decode = (data) => JSON.parse(new TextDecoder().decode(data));
      } else {
        throw new Error(`message encoding ${channel.messageEncoding} is not one padtrack writes`);
      }
    } catch (e) {
      this.problems.push(`${channel.topic}: schema ${schema ? schema.name : "(none)"}: ${e.message}`);
      decode = () => {
        throw new Error("no decoder");
      };
    }
    this.byChannel.set(channel.id, decode);
    return decode;
  }

  decode(schema, channel, message) {
    try {
      this.decoderFor(schema, channel)(message.data);
      this.decoded[channel.topic] = (this.decoded[channel.topic] ?? 0) + 1;
    } catch (e) {
      if (e.message !== "no decoder") {
        this.problems.push(`${channel.topic}: message at ${message.logTime} does not decode: ${e.message}`);
      }
    }
  }
}

function tally(into, topic) {
  into[topic] = (into[topic] ?? 0) + 1;
}

async function readIndexed(bytes, handlers, problems) {
  const reader = await McapIndexedReader.Initialize({
    readable: readable(bytes),
    decompressHandlers: handlers,
  });
  const decoder = new Decoder(problems);
  const topics = {};
  const perChannel = new Map();
  let count = 0n;
  let start = null;
  let end = null;
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    const channel = reader.channelsById.get(m.channelId);
    if (!channel) {
      problems.push(`indexed: message on unknown channel ${m.channelId}`);
      continue;
    }
    count += 1n;
    perChannel.set(m.channelId, (perChannel.get(m.channelId) ?? 0n) + 1n);
    tally(topics, channel.topic);
    start = start === null || m.logTime < start ? m.logTime : start;
    end = end === null || m.logTime > end ? m.logTime : end;
    decoder.decode(reader.schemasById.get(channel.schemaId), channel, m);
  }
  const attachments = [];
  for await (const a of reader.readAttachments({ validateCrcs: true })) {
    attachments.push([a.name, a.mediaType, a.data.length]);
  }
  const metadata = {};
  for await (const md of reader.readMetadata()) {
    metadata[md.name] = Object.fromEntries(md.metadata);
  }
  const stats = reader.statistics;
  if (!stats) {
    problems.push("indexed: no Statistics record");
  } else {
    const expect = (what, got, want) => {
      if (got !== want) {
        problems.push(`indexed: statistics ${what} ${want}, read ${got}`);
      }
    };
    expect("messageCount", count, stats.messageCount);
    expect("chunkCount", reader.chunkIndexes.length, stats.chunkCount);
    expect("attachmentCount", attachments.length, stats.attachmentCount);
    expect("metadataCount", Object.keys(metadata).length, stats.metadataCount);
    expect("channelCount", reader.channelsById.size, stats.channelCount);
    expect("schemaCount", reader.schemasById.size, stats.schemaCount);
    if (count > 0n) {
      expect("messageStartTime", start, stats.messageStartTime);
      expect("messageEndTime", end, stats.messageEndTime);
    }
    for (const [id, n] of stats.channelMessageCounts) {
      expect(`channelMessageCounts[${id}]`, perChannel.get(id) ?? 0n, n);
    }
    for (const id of perChannel.keys()) {
      if (!stats.channelMessageCounts.has(id)) {
        problems.push(`indexed: channel ${id} has messages but no statistics count`);
      }
    }
  }
  if (reader.attachmentIndexes.length !== attachments.length) {
    problems.push(`indexed: ${reader.attachmentIndexes.length} attachment indexes, ${attachments.length} attachments`);
  }
  return {
    messages: Number(count),
    start_ns: start === null ? null : start.toString(),
    end_ns: end === null ? null : end.toString(),
    topics,
    decoded: decoder.decoded,
    chunks: reader.chunkIndexes.length,
    attachments,
    metadata,
    statistics: stats
      ? {
          messages: Number(stats.messageCount),
          chunks: stats.chunkCount,
          attachments: stats.attachmentCount,
          metadata: stats.metadataCount,
          start_ns: stats.messageStartTime.toString(),
          end_ns: stats.messageEndTime.toString(),
        }
      : null,
  };
}

function readStream(bytes, handlers, problems) {
  const reader = new McapStreamReader({ decompressHandlers: handlers, validateCrcs: true });
  reader.append(bytes);
  const schemas = new Map();
  const channels = new Map();
  const decoder = new Decoder(problems);
  const topics = {};
  const attachments = [];
  const metadata = {};
  let messages = 0;
  let footer = false;
  for (let record; (record = reader.nextRecord()); ) {
    switch (record.type) {
      case "Schema":
        schemas.set(record.id, record);
        break;
      case "Channel":
        channels.set(record.id, record);
        break;
      case "Message": {
        const channel = channels.get(record.channelId);
        if (!channel) {
          problems.push(`stream: message on unknown channel ${record.channelId}`);
          break;
        }
        messages += 1;
        tally(topics, channel.topic);
        decoder.decode(schemas.get(channel.schemaId), channel, record);
        break;
      }
      case "Attachment":
        attachments.push([record.name, record.mediaType, record.data.length]);
        break;
      case "Metadata":
        metadata[record.name] = Object.fromEntries(record.metadata);
        break;
      case "Footer":
        footer = true;
        break;
      default:
        break;
    }
  }
  if (!reader.done()) {
    problems.push(`stream: ${reader.bytesRemaining()} bytes left unread (not a complete MCAP file)`);
  }
  if (!footer) {
    problems.push("stream: no footer");
  }
  return { messages, topics, decoded: decoder.decoded, attachments, metadata };
}

function same(what, a, b, problems) {
  const sa = JSON.stringify(a);
  const sb = JSON.stringify(b);
  if (sa !== sb) {
    problems.push(`indexed and stream readers disagree on ${what}: ${sa} vs ${sb}`);
  }
}

async function main() {
  const files = process.argv.slice(2);
  if (files.length === 0) {
    console.error("usage: read_recordings.js FILE.mcap...");
    process.exit(2);
  }
  const handlers = await loadDecompressHandlers();
  const out = {};
  let failed = false;
  for (const path of files) {
    const problems = [];
    const bytes = new Uint8Array(fs.readFileSync(path));
    let indexed = null;
    let stream = null;
    try {
      indexed = await readIndexed(bytes, handlers, problems);
    } catch (e) {
      problems.push(`indexed: ${e.message}`);
    }
    try {
      stream = readStream(bytes, handlers, problems);
    } catch (e) {
      problems.push(`stream: ${e.message}`);
    }
    if (indexed && stream) {
      same("message count", indexed.messages, stream.messages, problems);
      same("topics", sortKeys(indexed.topics), sortKeys(stream.topics), problems);
      same("attachments", indexed.attachments.slice().sort(), stream.attachments.slice().sort(), problems);
      same("metadata", sortKeys(indexed.metadata), sortKeys(stream.metadata), problems);
      same("decoded messages", sortKeys(indexed.decoded), sortKeys(indexed.topics), problems);
      same("decoded messages (stream)", sortKeys(stream.decoded), sortKeys(stream.topics), problems);
    }
    failed ||= problems.length > 0;
    out[path] = { indexed, stream, problems };
  }
  console.log(JSON.stringify(out));
  process.exit(failed ? 1 : 0);
}

function sortKeys(o) {
  return Object.fromEntries(Object.entries(o).sort(([a], [b]) => (a < b ? -1 : a > b ? 1 : 0)));
}

main().catch((e) => {
  console.error(e.stack ?? String(e));
  process.exit(2);
});
