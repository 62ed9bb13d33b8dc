// The present pass's per-pixel work, shared by its compute and fragment
// forms. The arithmetic mirrors src/render/present_reference.rs.

layout(set = 0, binding = 0) uniform sampler2DArray layers;
layout(std430, set = 0, binding = 2) readonly buffer Transfer { float lut[]; };
// Where to start looking for y's code: for bucket k = floor(sqrt(y) * K), a
// code at or below the answer (sqrt spreads the dark codes over many buckets).
layout(std430, set = 0, binding = 3) readonly buffer TransferIndex { uint lut_index[]; };
#define INDEX_BUCKETS 1024u

layout(push_constant) uniform Push {
    vec4 hinv0;          // rows of the inverse homography (xyz)
    vec4 hinv1;
    vec4 hinv2;
    ivec2 origin;        // tile's top-left monitor pixel
    ivec2 size;          // tile size
    ivec2 layer_size;    // the layer's rectangle
    uint layer;
    uint orient;         // bit 0 flip x, bit 1 flip y, bits 2-3 quarter turns, bit 4 no warp
    float gain_ratio;    // G_ref / G_plane
    uint lut_base;       // first LUT entry of this plane
    uint max_code;
    uint dither;
} pc;

const uint BAYER8[64] = uint[64](
    0u, 32u, 8u, 40u, 2u, 34u, 10u, 42u,
    48u, 16u, 56u, 24u, 50u, 18u, 58u, 26u,
    12u, 44u, 4u, 36u, 14u, 46u, 6u, 38u,
    60u, 28u, 52u, 20u, 62u, 30u, 54u, 22u,
    3u, 35u, 11u, 43u, 1u, 33u, 9u, 41u,
    51u, 19u, 59u, 27u, 49u, 17u, 57u, 25u,
    15u, 47u, 7u, 39u, 13u, 45u, 5u, 37u,
    63u, 31u, 55u, 23u, 61u, 29u, 53u, 21u);

// Tile-local (ideal) coordinates -> layer coordinates.
vec2 ideal_to_layer(vec2 q) {
    vec2 wh = vec2(pc.layer_size);
    uint turns = (pc.orient >> 2) & 3u;
    vec2 uv;
    if (turns == 0u) uv = q;
    else if (turns == 1u) uv = vec2(q.y, wh.y - q.x);
    else if (turns == 2u) uv = wh - q;
    else uv = vec2(wh.x - q.y, q.x);
    if ((pc.orient & 1u) != 0u) uv.x = wh.x - uv.x;
    if ((pc.orient & 2u) != 0u) uv.y = wh.y - uv.y;
    return uv;
}

vec4 fetch(ivec2 p) {
    return texelFetch(layers, ivec3(p, pc.layer), 0);
}

// Last code c with lut[c] <= y (the same code the reference's binary search
// finds), then the nearer code in luminance or the dithered choice between c
// and c + 1.
uint encode(float y, float threshold) {
    y = y > 0.0 ? min(y, 1.0) : 0.0;
    uint plane = pc.lut_base / (pc.max_code + 1u);
    uint k = min(uint(sqrt(y) * float(INDEX_BUCKETS)), INDEX_BUCKETS);
    uint c = lut_index[plane * (INDEX_BUCKETS + 1u) + k];
    // Deep monitors put many codes in one bucket (about 60 near white at 16
    // bits): a binary search up to the next bucket's start, not a scan.
    uint hi = k < INDEX_BUCKETS ? lut_index[plane * (INDEX_BUCKETS + 1u) + k + 1u] : pc.max_code;
    while (c < hi) {
        uint mid = (c + hi + 1u) / 2u;
        if (lut[pc.lut_base + mid] <= y) c = mid; else hi = mid - 1u;
    }
    // The scans make the result exact whatever sqrt's rounding did.
    while (c > 0u && lut[pc.lut_base + c] > y) c--;
    while (c < pc.max_code && lut[pc.lut_base + c + 1u] <= y) c++;
    if (c >= pc.max_code) {
        return pc.max_code;
    }
    float g0 = lut[pc.lut_base + c];
    float g1 = lut[pc.lut_base + c + 1u];
    precise float excess = y - g0;
    precise float step = g1 - g0;
    bool up = pc.dither != 0u ? excess > threshold * step : excess >= 0.5 * step;
    return c + (up ? 1u : 0u);
}

// The display value of monitor pixel m, tile pixel t.
vec4 present_pixel(ivec2 t, ivec2 m) {
    precise vec3 local = vec3(vec2(t) + 0.5, 1.0);
    vec2 ideal;
    if ((pc.orient & 16u) != 0u) {
        // No warp: tile pixel centres are texel centres (exact in f32).
        ideal = local.xy;
    } else {
        // Spelled out, not dot(): the CPU reference adds the terms in this order.
        precise vec3 h = vec3(
            (pc.hinv0.x * local.x + pc.hinv0.y * local.y) + pc.hinv0.z * local.z,
            (pc.hinv1.x * local.x + pc.hinv1.y * local.y) + pc.hinv1.z * local.z,
            (pc.hinv2.x * local.x + pc.hinv2.y * local.y) + pc.hinv2.z * local.z);
        ideal = h.xy / h.z;
    }
    vec2 p = ideal_to_layer(ideal);
    vec4 c = vec4(0.0);
    vec2 wh = vec2(pc.layer_size);
    if (p.x >= 0.0 && p.y >= 0.0 && p.x <= wh.x && p.y <= wh.y) {
        precise vec2 s = p - 0.5;
        vec2 i0 = floor(s);
        precise vec2 f = s - i0;
        ivec2 a = clamp(ivec2(i0), ivec2(0), pc.layer_size - 1);
        if (f.x == 0.0 && f.y == 0.0) {
            // What the bilinear sum below gives when both weights are 0.
            c = fetch(a);
        } else {
            ivec2 b = clamp(ivec2(i0) + 1, ivec2(0), pc.layer_size - 1);
            precise vec4 top = fetch(a) * (1.0 - f.x) + fetch(ivec2(b.x, a.y)) * f.x;
            precise vec4 bottom = fetch(ivec2(a.x, b.y)) * (1.0 - f.x) + fetch(b) * f.x;
            c = top * (1.0 - f.y) + bottom * f.y;
        }
    }
    float threshold = (float(BAYER8[(m.y & 7) * 8 + (m.x & 7)]) + 0.5) / 64.0;
    precise vec3 y = c.rgb * pc.gain_ratio;
    uvec3 code = uvec3(encode(y.r, threshold), encode(y.g, threshold), encode(y.b, threshold));
    return vec4(vec3(code) / float(pc.max_code), 1.0);
}
