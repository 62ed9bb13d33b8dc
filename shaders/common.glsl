// Shared by several shaders (tests #include).
#define MAX_VIEWS 6

// What layer_remap.comp does to a texel; mirrored on the CPU by the compute test.
vec4 remap_texel(vec4 c, int layer) {
    return c.bgra * 2.0 + vec4(float(layer));
}
