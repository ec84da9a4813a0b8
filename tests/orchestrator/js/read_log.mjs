// Reads a run log with MCAP's official TypeScript reader (@mcap/core), its zstd chunks
// decompressed by fzstd, and prints JSON: the profile, the chunks' compressions, per topic
// the schema name and message count, the metadata names and the attachment names.
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { decompress } from "fzstd";

const file = await open(process.argv[2], "r");
const readable = {
  size: async () => BigInt((await file.stat()).size),
  read: async (offset, size) => {
    const buffer = new Uint8Array(Number(size));
    await file.read(buffer, 0, Number(size), Number(offset));
    return buffer;
  },
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) },
});
const topics = {};
for await (const message of reader.readMessages()) {
  const channel = reader.channelsById.get(message.channelId);
  const schema = reader.schemasById.get(channel.schemaId);
  const entry = (topics[channel.topic] ??= { schema: schema.name, count: 0 });
  entry.count += 1;
  JSON.parse(new TextDecoder().decode(message.data)); // every message is JSON
}
const metadata = [];
for await (const record of reader.readMetadata()) metadata.push(record.name);
const attachments = [];
for await (const record of reader.readAttachments()) attachments.push(record.name);
const compressions = [...new Set(reader.chunkIndexes.map((c) => c.compression))];
console.log(JSON.stringify({ profile: reader.header.profile, compressions, topics, metadata, attachments }));
await file.close();
