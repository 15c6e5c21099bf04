// Pelt's three.js module: what a glTF cannot carry, added to a Pelt export loaded by three's stock
// GLTFLoader. Pinned to three 0.187.0 (package.json); it patches WebGLRenderer's built-in materials
// through onBeforeCompile, so a three.js release that renames a shader chunk needs this file updated.
//
//   import { applyPelt } from "./pelt.js";
//   const gltf = await new GLTFLoader().loadAsync("coat.glb");
//   await applyPelt(gltf, { url: "coat.glb" });   // finds coat_lut.png beside it
//   scene.add(gltf.scene);
//
// What it adds, as Pelt's live materials compute it (shaders/materials.py), reading only what the
// export writes:
// - the angle fade: a shell fades out within its Shell Fade Angle of edge-on, a fin fades in there
//   (material extras pelt_shell_fade_angle, pelt_fin_fade_angle; the NORMAL attribute is the skin's);
// - the fins' chord weight: a fin's coverage is 1 - (1 - alpha)^w, w the vertex attribute _FIN_WEIGHT;
// - the sheen: the lookup texture (*_lut.png, its name in the material extra pelt_lut) read at
//   (T.L, T.V) for each directional and point light, T the vertex attribute _HAIR_TANGENT, replacing
//   the view-independent average that the export baked into the base colour (pelt_sheen_in_base_color);
// - light through the strands for each directional and point light, and the ambient light (three's
//   ambient, hemisphere and probe lights) taken pelt_ambient_gain times as strongly as a lamp's
//   (extras pelt_transmission, pelt_forward, pelt_terminator, pelt_ambient_gain).
// Fins come only in an export made with Fins on (a node with the extra pelt_fins); `fins: false`
// hides them. Without this module a stock importer shows the shells alone, which already read as fur.

import * as THREE from "three";

const FLOOR = 1e-4;   // transmittances floored above 0, as in Pelt's materials

const VERTEX_DECLARATIONS = /* glsl */ `
attribute vec3 _hair_tangent;
varying vec3 vPeltNormal;
varying vec3 vPeltTangent;
#ifdef PELT_FIN
attribute float _fin_weight;
varying float vPeltFinWeight;
#endif
`;

const VERTEX_BODY = /* glsl */ `
vPeltNormal = normalize(normalMatrix * objectNormal);
vPeltTangent = normalize(mat3(modelViewMatrix) * _hair_tangent);
#ifdef PELT_FIN
vPeltFinWeight = _fin_weight;
#endif
`;

const FRAGMENT_DECLARATIONS = /* glsl */ `
uniform sampler2D peltLut;
uniform float peltSheenStrength;
uniform float peltSheenAverage;
uniform float peltSelfShadow;
uniform float peltHeight;
uniform float peltFadeSine;
uniform float peltTransmission;
uniform float peltForward;
uniform float peltTerminator;
uniform float peltAmbientGain;
varying vec3 vPeltNormal;
varying vec3 vPeltTangent;
#ifdef PELT_FIN
varying float vPeltFinWeight;
#endif

// primary lobe plus half the secondary, at (u, v) = (T.L, T.V) in [-1, 1]
float peltLobe(float u, float v) {
  vec3 t = texture2D(peltLut, vec2(u, v) * 0.5 + 0.5).rgb;
  return t.g + 0.5 * t.b;
}

// light through the strands, per unit of the light's colour: what a strand catches of it, sent on
// towards the viewer about the light's own direction, fading out at the skin's terminator
float peltThrough(vec3 toLight, vec3 T, vec3 N, vec3 V) {
  float caught = length(toLight - dot(T, toLight) * T);
  return caught * exp(-peltForward * (1.0 + dot(toLight, V))) * clamp(dot(N, toLight) / peltTerminator, 0.0, 1.0);
}
`;

// After <map_fragment>: the coverage and the colour, before three's lights relight it. The sheen
// goes in as a diffuse colour (sheen / irradiance), so three's own lighting multiplies it back by
// each light's irradiance, with its shadow where the renderer has one: as in Pelt's materials.
const FRAGMENT_BODY = /* glsl */ `
{
  vec3 pN = normalize(vPeltNormal);
  vec3 pV = normalize(vViewPosition);
  vec3 pT = normalize(vPeltTangent);
  float facing = abs(dot(pN, pV));
  float fade = clamp(facing / max(peltFadeSine, 1e-4), 0.0, 1.0);
#ifdef PELT_FIN
  float coverage = 1.0 - pow(max(1.0 - diffuseColor.a, ${FLOOR}), vPeltFinWeight);
  diffuseColor.a = coverage * (1.0 - fade);
  float height = clamp(1.0 - vMapUv.y, 0.0, 1.0);   // glTF's v runs down: a fin's texture rises from the skin
#else
  diffuseColor.a *= fade;
  float height = peltHeight;
#endif
  float shade = mix(peltSelfShadow, 1.0, height);
  float tv = dot(pT, pV);
  vec3 sheen = vec3(0.0);
  vec3 irradiance = vec3(0.0);
  vec3 through = vec3(0.0);
#if NUM_DIR_LIGHTS > 0
  #pragma unroll_loop_start
  for (int i = 0; i < NUM_DIR_LIGHTS; i++) {
    {   // (a scope of its own: three unrolls the loop into one block)
      vec3 toLight = directionalLights[i].direction;
      vec3 e = directionalLights[i].color * max(dot(pN, toLight), 0.0);
      sheen += e * peltLobe(dot(pT, toLight), tv);
      irradiance += e;
      through += directionalLights[i].color * peltThrough(toLight, pT, pN, pV);
    }
  }
  #pragma unroll_loop_end
#endif
#if NUM_POINT_LIGHTS > 0
  #pragma unroll_loop_start
  for (int i = 0; i < NUM_POINT_LIGHTS; i++) {
    {
      vec3 offset = pointLights[i].position + vViewPosition;
      vec3 toLight = normalize(offset);
      vec3 light = pointLights[i].color * getDistanceAttenuation(length(offset), pointLights[i].distance, pointLights[i].decay);
      vec3 e = light * max(dot(pN, toLight), 0.0);
      sheen += e * peltLobe(dot(pT, toLight), tv);
      irradiance += e;
      through += light * peltThrough(toLight, pT, pN, pV);
    }
  }
  #pragma unroll_loop_end
#endif
  // the ambient light on the skin, as three relights it (its own units: a lamp's irradiance is
  // colour x N.L, and both go through the same Lambert lobe)
  vec3 ambient = getAmbientLightIrradiance(ambientLightColor);
#if defined( USE_LIGHT_PROBES )
  ambient += getLightProbeIrradiance(lightProbe, pN);
#endif
#if NUM_HEMI_LIGHTS > 0
  #pragma unroll_loop_start
  for (int i = 0; i < NUM_HEMI_LIGHTS; i++) {
    ambient += getHemisphereLightIrradiance(hemisphereLights[i], pN);
  }
  #pragma unroll_loop_end
#endif
  vec3 lit = irradiance + ambient;
  vec3 floored = max(lit, vec3(1e-6));
  // the exported colour holds the shade and the averaged sheen: the hair's own colour is what is left
  vec3 hair = max(diffuseColor.rgb - shade * peltSheenAverage, 0.0);
  vec3 gain = (irradiance + peltAmbientGain * ambient + 1e-6) / (lit + 1e-6);
  vec3 ratio = sheen / floored;
  diffuseColor.rgb = max(hair * gain + shade * peltSheenStrength * ratio
                         + hair / max(shade, 1e-4) * peltTransmission * through / floored, 0.0);
}
`;

// After <normal_fragment_begin>: every card is shaded with the skin's normal, on either side (a fin
// lit by its own normal would flash as it turns; a shell seen from behind would go dark).
const NORMAL_BODY = /* glsl */ `
normal = normalize(vPeltNormal);
nonPerturbedNormal = normal;
`;

function isPeltMaterial(material) {
  return material && material.userData && (material.userData.pelt_kind === "shell" || material.userData.pelt_kind === "fin");
}

function patch(material, lut, sheenScale) {
  const x = material.userData;
  const fin = x.pelt_kind === "fin";
  const uniforms = {
    peltLut: { value: lut },
    peltSheenStrength: { value: lut ? (x.pelt_sheen_strength ?? 0.0) * sheenScale : 0.0 },
    peltSheenAverage: { value: lut ? x.pelt_sheen_in_base_color ?? 0.0 : 0.0 },
    peltSelfShadow: { value: x.pelt_self_shadow ?? 1.0 },
    peltHeight: { value: x.pelt_height ?? 1.0 },
    peltFadeSine: { value: Math.sin(fin ? x.pelt_fin_fade_angle ?? 0.0 : x.pelt_shell_fade_angle ?? 0.0) },
    // (an export from before these extras: no light through the strands, no ambient gain)
    peltTransmission: { value: x.pelt_transmission ?? 0.0 },
    peltForward: { value: x.pelt_forward ?? 4.0 },
    peltTerminator: { value: x.pelt_terminator ?? 0.15 },
    peltAmbientGain: { value: x.pelt_ambient_gain ?? 1.0 },
  };
  material.userData.peltUniforms = uniforms;
  material.defines = { ...(material.defines || {}), ...(fin ? { PELT_FIN: "" } : {}) };
  material.onBeforeCompile = (shader) => {
    Object.assign(shader.uniforms, uniforms);
    shader.vertexShader = VERTEX_DECLARATIONS + shader.vertexShader.replace(
      "#include <defaultnormal_vertex>", "#include <defaultnormal_vertex>\n" + VERTEX_BODY);
    // (declared after the light uniforms, which the sheen reads)
    shader.fragmentShader = shader.fragmentShader
      .replace("#include <lights_pars_begin>", "#include <lights_pars_begin>\n" + FRAGMENT_DECLARATIONS)
      .replace("#include <map_fragment>", "#include <map_fragment>\n" + FRAGMENT_BODY)
      .replace("#include <normal_fragment_begin>", "#include <normal_fragment_begin>\n" + NORMAL_BODY);
  };
  material.customProgramCacheKey = () => (fin ? "pelt-fin" : "pelt-shell");
  material.needsUpdate = true;
}

/**
 * Add the angle fade, the fins' chord weight and the sheen to a loaded Pelt export.
 * @param {object} gltf  what GLTFLoader returned
 * @param {object} [options]
 * @param {string} [options.url]      the .glb's address: its lookup texture is found beside it
 * @param {THREE.Texture} [options.lut]  the lookup texture, if already loaded (else from the material extra pelt_lut)
 * @param {boolean} [options.fins=true]  show the fins (if the export has them)
 * @param {boolean} [options.sheen=true] the per-light sheen; off keeps the exported average
 * @param {number} [options.sheenScale=1] times the exported Sheen strength (0: no sheen at all)
 * @returns {Promise<{shells: number, fins: number, lut: THREE.Texture|null}>} the materials patched
 */
export async function applyPelt(gltf, options = {}) {
  const { url = "", fins = true, sheen = true, sheenScale = 1.0 } = options;
  const materials = new Set();
  gltf.scene.traverse((object) => {
    if (object.userData && object.userData.pelt_fins) object.visible = fins;
    if (!object.isMesh) return;
    for (const m of Array.isArray(object.material) ? object.material : [object.material]) {
      if (isPeltMaterial(m)) materials.add(m);
    }
  });
  let lut = options.lut || null;
  const named = [...materials].map((m) => m.userData.pelt_lut).find(Boolean);
  if (sheen && !lut && named) {
    lut = await new THREE.TextureLoader().loadAsync(new URL(named, new URL(url, globalThis.location?.href)).href);
  }
  if (lut) {
    // data, not colour; no mip maps: the sheen's (u, v) are not smooth across a stack of shells
    lut.colorSpace = THREE.NoColorSpace;
    lut.generateMipmaps = false;
    lut.minFilter = lut.magFilter = THREE.LinearFilter;
    lut.wrapS = lut.wrapT = THREE.ClampToEdgeWrapping;
    lut.needsUpdate = true;
  }
  let shells = 0, finCount = 0;
  for (const m of materials) {
    patch(m, sheen ? lut : null, sheenScale);
    if (m.userData.pelt_kind === "fin") finCount++; else shells++;
  }
  return { shells, fins: finCount, lut };
}

export default applyPelt;
