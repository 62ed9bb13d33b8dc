// Depth filter on the stored depth of a reversed-Z, infinite-far projection
// (s = near_clip / z = D * near_clip). Step for step the arithmetic of
// StoredDepthFilter::weights_shader in src/optics/depth_filter.rs, so the GPU
// and the CPU reference agree bit for bit: one subtraction and one product per
// pixel (both correctly rounded in Vulkan), no division.
//
// Include after declaring DEPTH_FILTER_SET and DEPTH_FILTER_BINDING.

#define MAX_PLANES 32
#define FILTER_NONE 0u
#define FILTER_TENT 1u
#define FILTER_BOX 2u

layout(std430, set = DEPTH_FILTER_SET, binding = DEPTH_FILTER_BINDING) readonly buffer DepthFilter {
    uint plane_count;
    uint kind;
    uint pad0;
    uint pad1;
    float thresholds[MAX_PLANES];  // S_i, near to far
    float inv_spacing[MAX_PLANES]; // 1 / (S_i - S_{i+1})
    float midpoints[MAX_PLANES];   // (S_i + S_{i+1}) / 2
} filter_params;

// Weight of plane `plane` (0 = nearest) for stored depth `s`.
float plane_weight(uint plane, float s) {
    uint n = filter_params.plane_count;
    if (filter_params.kind == FILTER_NONE) {
        return 1.0;
    }
    uint i;
    float near_w;
    if (n == 1u || s >= filter_params.thresholds[0]) {
        i = 0u;
        near_w = 1.0;
    } else if (!(s > filter_params.thresholds[n - 1u])) {
        i = n - 2u;
        near_w = 0.0;
    } else {
        i = 0u;
        while (i + 2u < n && s < filter_params.thresholds[i + 1u]) {
            i++;
        }
        if (filter_params.kind == FILTER_TENT) {
            near_w = min((s - filter_params.thresholds[i + 1u]) * filter_params.inv_spacing[i], 1.0);
        } else {
            near_w = s >= filter_params.midpoints[i] ? 1.0 : 0.0;
        }
    }
    if (plane == i) {
        return near_w;
    }
    if (plane == i + 1u) {
        return 1.0 - near_w;
    }
    return 0.0;
}
