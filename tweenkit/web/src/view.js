// `tweenkit view`: the clips embedded in the page, played in sync.
import * as THREE from "three";
import { Player, clipFromJson, decodeBytes, loadMesh } from "./player.js";

const data = JSON.parse(document.getElementById("tweenkit-data").textContent);
const player = new Player(document.querySelector(".player"));
// glTF meshes parse asynchronously: the clips show once they are ready (``ready`` for scripts).
const ready = Promise.all((data.meshes || []).map((m) => loadMesh(decodeBytes(m)))).then((meshes) => {
  player.setClips(data.clips.map(clipFromJson), true, meshes);
  window.tweenkit.player = player;
});
window.tweenkit = { data, ready, THREE, loadMesh, decodeBytes }; // three.js and the loader too, for scripts and tests

