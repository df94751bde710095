"""GLSL 3.30 shaders: the world pass (RGB + instance id), the sky, and the opening apertures."""

SKY_FUNCTION = """
uniform vec3 u_sun_dir;
uniform vec3 u_sun_color;
uniform vec3 u_sky_zenith;
uniform vec3 u_sky_horizon;
uniform float u_exposure;
vec3 sky_dome(vec3 dir) {
    return mix(u_sky_horizon, u_sky_zenith, sqrt(clamp(dir.z, 0.0, 1.0)));
}
float pow_1024(float x) {
    x *= x; x *= x; x *= x; x *= x; x *= x; x *= x; x *= x; x *= x; x *= x; x *= x;
    return x;
}
vec3 sky(vec3 dir) {
    float s = max(dot(dir, u_sun_dir), 0.0);
    float s4 = s * s * s * s;
    return sky_dome(dir) + u_sun_color * (pow_1024(s) * 6.0 + s4 * s4 * s4 * 0.18);
}
vec3 tone(vec3 c) {
    c *= u_exposure;
    return c / (vec3(1.0) + c) * 1.6;
}
"""

WORLD_VERTEX = """
#version 330
uniform mat4 u_viewproj;
uniform sampler2D u_jitter;
in vec3 in_pos;
in vec3 in_normal;
in vec3 in_color;
in float in_material;
in int in_id;
out vec3 v_pos;
out vec3 v_normal;
out vec3 v_color;
flat out float v_material;
flat out int v_id;
void main() {
    v_pos = in_pos;
    v_normal = in_normal;
    v_color = in_color * texelFetch(u_jitter, ivec2(in_id, 0), 0).rgb;
    v_material = in_material;
    v_id = in_id;
    gl_Position = u_viewproj * vec4(in_pos, 1.0);
}
"""

_WORLD_FRAGMENT_HEAD = """
#version 330
uniform vec3 u_cam;
uniform vec3 u_water_color;
uniform float u_fog;
uniform float u_wave_phase;
uniform float u_wave_amp;
in vec3 v_pos;
in vec3 v_normal;
in vec3 v_color;
flat in float v_material;
flat in int v_id;
layout(location = 0) out vec4 f_color;
layout(location = 1) out int f_id;
""" + SKY_FUNCTION + """
void main() {
    vec3 to_cam = u_cam - v_pos;
    float dist = length(to_cam);
    vec3 V = to_cam / dist;
    vec3 col;
"""

_WATER_SHADE = """
    // water: a few travelling waves in the normal, Fresnel mix of body colour and reflected sky
    vec2 p = v_pos.xy;
    vec2 g = vec2(0.0);
    g += 0.6 * vec2(0.8, 0.6) * cos(dot(p, vec2(0.8, 0.6)) * 1.3 + u_wave_phase);
    g += 0.4 * vec2(-0.5, 0.85) * cos(dot(p, vec2(-0.5, 0.85)) * 2.7 + 1.7 * u_wave_phase);
    float fade = 1.0 / (1.0 + dist * 0.02);
    vec3 N = normalize(vec3(-g * u_wave_amp * fade, 1.0));
    vec3 R = reflect(-V, N);
    R.z = abs(R.z);
    float m = 1.0 - max(dot(N, V), 0.0);
    float m2 = m * m;
    float fres = 0.02 + 0.98 * m2 * m2 * m;
    col = mix(u_water_color, sky_dome(R), fres);
    float glint = max(dot(R, u_sun_dir), 0.0);
    glint *= glint; glint *= glint; glint *= glint; glint *= glint; glint *= glint;
    glint *= glint; glint *= glint; glint *= glint; glint *= glint;  // ^512
    col += u_sun_color * glint * 0.4;
    float k = dist * u_fog;
    float fog = k / (1.0 + k);  // a cheap stand-in for 1 - exp(-k)
"""

_LAND_SHADE = """
    // objects carry no normals: flat face normals from screen-space derivatives; ground is smooth
    vec3 N = dot(v_normal, v_normal) > 0.25 ? normalize(v_normal) : normalize(cross(dFdx(v_pos), dFdy(v_pos)));
    if (dot(N, V) < 0.0) N = -N;
    float diffuse = max(dot(N, u_sun_dir), 0.0);
    vec3 ambient = mix(vec3(0.32, 0.30, 0.26), u_sky_zenith * 0.9 + vec3(0.08), N.z * 0.5 + 0.5);
    col = v_color * (ambient * 0.75 + u_sun_color * diffuse * 0.85);
    if (v_material > 0.5 && v_material < 1.5) {
        col = v_color * 1.6 + vec3(0.15);
    } else if (v_material > 2.5) {
        vec3 R = reflect(-V, N);
        col = v_color + sky_dome(R) * 0.35;
    }
    float k = dist * u_fog;
    float fog = k / (1.0 + k);  // a cheap stand-in for 1 - exp(-k)
    if (v_material > 0.5 && v_material < 1.5) fog *= 0.5;
"""

_WORLD_FRAGMENT_TAIL = """
    col = mix(col, u_sky_horizon, fog);
    f_color = vec4(tone(col), 1.0);
    f_id = v_id;
}
"""

# One program per surface kind instead of one with a branch on the material: llvmpipe shades a
# block of pixels through both sides of a branch, so the water's waves cost every land pixel too.
LAND_FRAGMENT = _WORLD_FRAGMENT_HEAD + _LAND_SHADE + _WORLD_FRAGMENT_TAIL  # lit, emissive and glass
WATER_FRAGMENT = _WORLD_FRAGMENT_HEAD + _WATER_SHADE + _WORLD_FRAGMENT_TAIL  # the water surface

SKY_VERTEX = """
#version 330
uniform mat4 u_inv_viewproj;
uniform vec3 u_cam;
in vec2 in_ndc;
out vec3 v_dir;
void main() {
    // points on the far plane are linear in NDC, so the ray direction interpolates exactly
    vec4 far = u_inv_viewproj * vec4(in_ndc, 1.0, 1.0);
    v_dir = far.xyz / far.w - u_cam;
    gl_Position = vec4(in_ndc, 1.0, 1.0);
}
"""

SKY_FRAGMENT = """
#version 330
in vec3 v_dir;
layout(location = 0) out vec4 f_color;
layout(location = 1) out int f_id;
""" + SKY_FUNCTION + """
void main() {
    vec3 dir = normalize(v_dir);
    f_color = vec4(tone(sky(dir)), 1.0);
    f_id = 0;
}
"""

APERTURE_VERTEX = """
#version 330
uniform mat4 u_viewproj;
in vec3 in_pos;
in int in_id;
flat out int v_id;
void main() {
    v_id = in_id;
    gl_Position = u_viewproj * vec4(in_pos, 1.0);
}
"""

APERTURE_FRAGMENT = """
#version 330
flat in int v_id;
layout(location = 0) out int f_id;
void main() {
    f_id = v_id;
}
"""
