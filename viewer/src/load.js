// The embedded hierarchy: the .mra bytes, gzip-compressed and base64-encoded, in
// <script type="application/octet-stream" id="molmra-data"> (written by molmra view).

// Both decoders skip the line breaks (ASCII whitespace) of the embedded text.
function base64Bytes(text) {
    if (typeof Uint8Array.fromBase64 === 'function') return Uint8Array.fromBase64(text);
    const bin = atob(text);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
}

/** The embedded .mra file as an ArrayBuffer (decompressed with DecompressionStream). */
export async function embeddedHierarchy(doc = document) {
    const el = doc.getElementById('molmra-data');
    const text = el ? el.textContent.trim() : '';
    if (!text || text[0] === '<') // empty, or the placeholder comment of the unfilled page
        throw new Error('this page holds no hierarchy: write one with `molmra view IN.mra -o OUT.html`');
    return gunzip(base64Bytes(text));
}

/**
 * Decompresses a gzip stream with the browser's DecompressionStream (which checks gzip's
 * CRC-32 and length) into one buffer, preallocated from the trailer's length field
 * (decompressed size mod 2^32; the buffer grows if that is short). Several times faster
 * than new Response(stream).arrayBuffer() for large data.
 */
export async function gunzip(gz) {
    const ds = new DecompressionStream('gzip');
    const writer = ds.writable.getWriter();
    writer.write(gz).catch(() => {}); // errors surface on the reading side
    writer.close().catch(() => {});
    const n = gz.length;
    const isize = n >= 4 ? (gz[n - 4] | (gz[n - 3] << 8) | (gz[n - 2] << 16) | (gz[n - 1] << 24)) >>> 0 : 0;
    let out = new Uint8Array(Math.max(isize, 1024));
    let used = 0;
    const reader = ds.readable.getReader();
    for (;;) {
        const { done, value } = await reader.read();
        if (done) break;
        if (used + value.length > out.length) {
            const bigger = new Uint8Array(Math.max(2 * out.length, used + value.length));
            bigger.set(out.subarray(0, used));
            out = bigger;
        }
        out.set(value, used);
        used += value.length;
    }
    return used === out.length ? out.buffer : out.buffer.slice(0, used);
}
