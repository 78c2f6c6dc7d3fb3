// `tweenkit view`: the clips embedded in the page, played in sync.
import * as THREE from "three";
import { Player, clipFromJson, decodeBytes, loadMesh } from "./player.js";

const data = JSON.parse(document.getElementById("tweenkit-data").textContent);
const player = new Player(document.querySelector(".player"));
const notes = [...(data.notes || [])];

function showNotes() {
  const box = document.querySelector(".notes");
  box.hidden = !notes.length;
  box.replaceChildren(...notes.map((n) => Object.assign(document.createElement("div"), { textContent: n })));
}

// glTF meshes parse asynchronously: the clips show once they are ready (``ready`` for scripts). A mesh
// that cannot be drawn leaves its clips as skeletons, and the page says why: never a blank page.
const ready = Promise.all(
  (data.meshes || []).map((m) =>
    loadMesh(decodeBytes(m), data.draco).catch((e) => {
      notes.push(`The skinned mesh is not drawn, only the skeleton: ${e?.message || e}`);
      return null;
    }),
  ),
).then((meshes) => {
  player.setClips(data.clips.map(clipFromJson), true, meshes);
  window.tweenkit.player = player;
  showNotes();
});
showNotes();
window.tweenkit = { data, ready, THREE, loadMesh, decodeBytes, notes }; // three.js and the loader too, for scripts and tests

