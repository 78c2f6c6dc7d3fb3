// `tweenkit view`: the clips embedded in the page, played in sync.
import { Player, clipFromJson } from "./player.js";

const data = JSON.parse(document.getElementById("tweenkit-data").textContent);
const player = new Player(document.querySelector(".player"));
player.setClips(data.clips.map(clipFromJson));
window.tweenkit = { player, data };

