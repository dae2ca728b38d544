// Loads each GLB with three.js's GLTFLoader under Node (no browser, no WebGL) and prints one
// JSON line per file with what three.js built: mesh vertex count, skinned or not, bone count,
// morph target count, and each animation's duration and track count. Exits 1 on a failure.
import { readFile } from "node:fs/promises";

// three.js decodes embedded images with browser APIs (self.URL, Image, createImageBitmap) that
// Node lacks; this check reads geometry, skins and clips, so a texture may fail to decode
// (GLTFLoader then reports it and builds the material without it) as long as the loader runs.
globalThis.self ??= globalThis;
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

let failed = false;
for (const file of process.argv.slice(2)) {
  const bytes = await readFile(file);
  const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
  try {
    const gltf = await new GLTFLoader().parseAsync(buffer, "");
    const info = { file, vertices: 0, skinned: false, bones: 0, morphTargets: 0, animations: [] };
    gltf.scene.traverse((o) => {
      if (o.isMesh) {
        info.vertices += o.geometry.attributes.position.count;
        const morph = o.geometry.morphAttributes.position;
        if (morph) info.morphTargets = Math.max(info.morphTargets, morph.length);
      }
      if (o.isSkinnedMesh) {
        info.skinned = true;
        info.bones = o.skeleton.bones.length;
      }
    });
    for (const clip of gltf.animations) info.animations.push({ duration: clip.duration, tracks: clip.tracks.length });
    console.log(JSON.stringify(info));
  } catch (e) {
    console.log(JSON.stringify({ file, error: String(e) }));
    failed = true;
  }
}
process.exit(failed ? 1 : 0);
